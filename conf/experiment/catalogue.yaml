# @package _global_
# The continual-learning catalogue on the protocol: experiment=protocol (32x96, 100 frames, three
# replicates, the same scenes and pre-training) with the strategies and add-on combinations of
# docs/strategies-and-buffers.md, and without Table 5's ablation.
#   python train.py experiment=catalogue
# On both cores, one job per replicate x strategy (docs/protocol.md, "Parallel jobs"):
#   python train.py -m experiment=catalogue logger=none hydra/launcher=joblib \
#       hydra.launcher.n_jobs=2 hydra.sweep.dir=outputs/catalogue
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
