# @package _global_
# Loop closure on the synthetic world: python train.py experiment=loop
# Pre-training as in the main job and experiment=protocol (c = cityscapes_like at 32x96, cached
# and shared with them), then one KITTI-like scene that laps a 30 m block at 4 Hz and revisits
# its start from frame 150, through the pose-graph backend. metrics.json compares ate_m
# (optimised) with ate_m_odometry; docs/loop_closure.md has the committed result.
# The detector settings are sized for this scene (one lap = 154 frames) and for LoopNet's
# fallback descriptor (the depth encoder's features; no ImageNet MobileNet weights are bundled).
defaults:
  - override /slam: gtsam
pretraining:
  steps: 1000
  automask_warmup_steps: 300
stream:
  num_frames: 100
  height: 32
  width: 96
  scenes:
    - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment:
        name: kitti_like_loop
        base: kitti_like
        block_length_m: [30.0, 31.0]
        street_width_m: [11.0, 11.5]
        fps: 4.0
        time_jitter_s: 0.0
        stop_probability: 0.0
        start_from_rest_probability: 0.0
        cruise_speed_mps: [8.0, 8.0]
      scene: 0
      num_frames: 190
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
slam:
  detector:
    exclude_recent: 60        # about 40 % of a lap
    search_every: 1
    cooldown: 10
    similarity_threshold: 0.90  # at 32x96 with the pre-trained depth encoder's features the
                              # true revisits' cosine similarity is 0.83-0.95 (median 0.88) and no
                              # place 15 m or more away reaches 0.89 (every second-lap frame's
                              # descriptor against the first lap's, measured once)
  # verifier: the relative default (conf/slam/gtsam.yaml). On this scene with fixed pre-trained
  # networks it accepts no false pair where an absolute 0.35 accepts most (README "Loop
  # closure"); at 48x160 the absolute 0.35 was this experiment's setting before.
