# @package _global_
# Loop closure on the synthetic world: python train.py experiment=loop
# Pre-training as in experiment=protocol (c = cityscapes_like, cached and shared with it), then
# one KITTI-like scene that laps a 30 m block at 4 Hz and revisits its start from frame 154,
# through the pose-graph backend. metrics.json compares ate_m (optimised) with ate_m_odometry:
# measured 24.3 m against 68.3 m (3 loops accepted; t_err 27 % against 52 %), 4 min on 2 CPU cores.
# The detector settings are sized for this scene (one lap = 154 frames) and for LoopNet's
# fallback descriptor (the depth encoder's features; no ImageNet MobileNet weights are bundled).
defaults:
  - override /slam: gtsam
pretraining:
  steps: 1000
  automask_warmup_steps: 300
stream:
  num_frames: 100
  height: 48
  width: 160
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
    similarity_threshold: 0.95
  verifier:                   # measured with the absolute threshold: all 14 candidates above
    threshold: absolute       # 0.95 were true revisits (0.3-1.2 m apart), with photometric
    max_photometric_error: 0.35  # errors 0.22-0.30 under the PoseNet's wide-baseline loop
                              # transform; 0.15 rejected all of them. The relative default
                              # (conf/slam/gtsam.yaml) is measured on this scene with fixed
                              # pre-trained networks at 32x96 (README "Loop closure": it rejects
                              # the false pairs that 0.35 accepts), not yet in this experiment's
                              # online run at 48x160, so the run keeps the setting it was
                              # measured with.
