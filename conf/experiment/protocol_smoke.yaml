# @package _global_
# The whole evaluation protocol on tiny scenes, for tests: python train.py experiment=protocol_smoke
# experiment=protocol (its scenes, streams, strategies and tables) at 16 frames, 4 pre-training
# steps, c = 1 and two replicates so the statistics run (mean ± std, t intervals, paired
# differences): Tables 2-5, Fig. 5 and 6 and protocol.json; the numbers are meaningless.
# About 5 min on 2 CPU cores (a single replicate measured 2 min 25 s with OMP_NUM_THREADS=1).
defaults:
  - protocol
  - _self_
stream:
  num_frames: 16
pretraining:
  steps: 4
  batch_size: 2
  log_images_every_n_steps: 2
adaptation:
  update_cycles: 1
trainer:
  log_every_n_steps: 1
  enable_progress_bar: false
protocol:
  replicates: 2             # replicate r: these scene indices, seed + r (see protocol.yaml)
  replicate_scenes:
    - {k1: 0, r1: 0, k2: 1, r2: 1}
    - {k1: 2, r1: 2, k2: 3, r2: 3}
  segment_lengths_m: [1, 2, 3]          # the scenes drive 4-15 m
  retention_figure:
    frames: 16              # Fig. 6 shows frames up to this index
  ablation:                 # Table 5 on replicate 0: dual at c = 1, 2 on c -> k1
    update_cycles: [1, 2]
    streams: [[k1]]
