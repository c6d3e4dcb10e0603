# @package _global_
# Table 5 with adaptive update cycles: `dual` at c = 1..6 and with adaptive cycles (at most
# c = 5, stopping once a step lowered the loss by less than each threshold) on c -> k1 and
# c -> k2 of experiment=protocol (the same scenes, size and pre-training).
#   python train.py experiment=update_cycles [protocol.replicates=3]
# The protocol's own strategy is `fixed` alone: it does not adapt (a minute in all), so the run
# is the ablation; every replicate runs it (protocol.ablation.replicates: null).
defaults:
  - protocol
  - _self_
protocol:
  strategies: [fixed]
  replicates: 1
  ablation:
    replicates: null
    adaptive_thresholds: [0.005, 0.01, 0.02]
