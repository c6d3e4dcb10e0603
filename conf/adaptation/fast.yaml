# The fast preset: python train.py adaptation=fast
# The exact step's options (adaptation/base: continual_slam.adaptation.options.AdaptationOptions) with
# these approximations on, each an option of its own that can be set alone as well;
# docs/performance.md measures the preset against the authors' step and its accuracy cost.
defaults:
  - base
  - _self_
loss_scales: [0]            # the online loss on the finest scale only
split_replay: true          # replay batches encode only the replayed samples (rounding differs)
channels_last: true         # convolutions in channels-last memory (sums in another order)
adaptive_cycles:            # a learner's cycles on a frame stop once a step lowered its loss
  enabled: true             # by less than 0.5 % (at most update_cycles): of the thresholds
  min_relative_decrease: 0.005  # experiment=update_cycles tried, the most accurate
