# @package _global_
# The continual-learning catalogue on the protocol: experiment=protocol (32x96, 100 frames, three
# replicates, the same scenes and pre-training) with the strategies and add-on combinations of
# docs/strategies-and-buffers.md, and without Table 5's ablation.
#   python train.py experiment=catalogue
# scripts/run_catalogue.sh runs it as the published table was made: the pre-training and `fixed`
# first, then two halves of the strategies side by side (one thread each), then this command,
# which finds every scene finished and writes protocol.json and the tables.
# The add-ons keep their defaults (conf/addon/*.yaml): typical values of their papers, not tuned
# on this protocol.
defaults:
  - protocol
  - _self_
protocol:
  strategies:
    - dual
    - general
    - dual_ewc         # dual, EWC on the generalizer
    - general_si
    - general_mas
    - general_agem
    - general_agem_unprojected  # A-GEM's online-loss-only training without its projection
    - general_der
    - expert_distill
    - fixed            # no adaptation: the pre-trained networks as they are
  ablation:
    replicates: 0      # no Table 5 here (experiment=protocol has it)
