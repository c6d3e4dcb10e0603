# @package _global_
# The protocol with scenes long enough for KITTI's rotation scores (docs/protocol.md "Longer
# scenes"):   python train.py experiment=protocol_long
# or as parallel units (one per replicate x strategy, docs/protocol.md "Parallel jobs"):
#   python train.py -m experiment=protocol_long hydra/launcher=joblib \
#       hydra.launcher.n_jobs=2 hydra.sweep.dir=outputs/protocol_long
# experiment=protocol's environments, streams and strategies with 500-frame scene instances:
# every listed one drives 226-299 m and turns at least three corners (60 deg or more within
# 40 m; tests/evaluation/test_protocol_scenes.py checks both), so the devkit's 100 m and 200 m
# segments apply. Without Table 5 (it would multiply the run). Size: 32x96, as the protocol:
# its three replicates of the four strategies fit about four hours of two cores, 48x160 does
# not (docs/protocol.md gives the measured scene times).
defaults:
  - protocol
  - _self_
stream:
  num_frames: 500
protocol:
  replicate_scenes:
    - {k1: 0, r1: 0, k2: 2, r2: 2}
    - {k1: 4, r1: 4, k2: 6, r2: 8}
    - {k1: 14, r1: 10, k2: 18, r2: 12}
    - {k1: 20, r1: 14, k2: 24, r2: 16}
    - {k1: 31, r1: 18, k2: 34, r2: 19}
  segment_lengths_m: [100, 200]
  retention_figure:
    frames: 150             # Fig. 6: the first 150 frames, as the paper's
  ablation:
    replicates: 0           # no Table 5 (experiment=protocol runs it)
