# @package _global_
# Loop closure as a robot would drive it: python train.py experiment=loop
# One KITTI-like scene at KITTI's 10 Hz and speeds (8-9 m/s cruising, about 4.3 m/s through the
# corners, which the environment's lateral acceleration bounds, and one stop): a lap of a
# 40 m block (205 m, four right-angle corners) that comes back to its start and drives on
# (500 frames, 250-270 m), through the pose-graph backend. metrics.json compares the optimised
# path (ate_m) with the odometry alone (ate_m_odometry), the map after closure (map_fscore_50cm)
# with the odometry's (map_odometry_fscore_50cm), and the loops with the true revisits
# (loop_precision, loop_recall); docs/loop_closure.md has the committed runs.
# Pre-training: the main job's two cityscapes_like scenes (slow and straight: 6.5 m each, no
# turn) and two other routes of the same city driven at this scene's frame rate and speeds, each
# turning one corner (10 Hz, 7-9 m/s, 90 and 101 degrees, up to 3.2 deg and 0.86 m per frame),
# 600 steps (the main job takes 800; 600 keep the run within 15 minutes on 2 cores).
# Departure from the paper: the velocity loss weighs 0.5 (the paper's lambda is 0.05), in the
# pre-training and online. With 0.05 the turning pre-training collapses to a depth near the
# DepthNet's minimum and millimetre steps, from which the deployment does not recover; with 0.5
# its steps follow the truth (docs/loop_closure.md).
defaults:
  - override /slam: gtsam
loss:
  velocity_weight: 0.5      # the paper's 0.05 collapses the turning pre-training (see above)
pretraining:
  steps: 600                # the main job's 800 took the run to 17 minutes
  seed: 0                   # replicates (seed=1, 2 with stream.scenes.0.scene=2, 4) share one
                            # pre-training, as the protocol's replicates do
stream:
  height: 32
  width: 96
  pretraining_scenes:
    - &cityscapes_scene
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: cityscapes_like
      scene: 1
      num_frames: 100
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
    - {<<: *cityscapes_scene, scene: 3}
    - &turning_scene
      <<: *cityscapes_scene
      environment:
        name: cityscapes_like   # the same city (one environment), driven faster and turning
        base: cityscapes_like
        fps: 10.0
        block_length_m: [28.0, 40.0]
        cruise_speed_mps: [7.0, 9.0]
        start_from_rest_probability: 0.0
        stop_probability: 0.0
      scene: 0
      num_frames: 150
    - {<<: *turning_scene, scene: 2}
  scenes:
    - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment:
        name: kitti_like_loop
        base: kitti_like
        block_length_m: [40.0, 42.0]
        street_width_m: [11.0, 11.5]
        fps: 10.0
        time_jitter_s: 0.0
        stop_probability: 0.0           # (one stop is always sampled: the distance skip meets it)
        start_from_rest_probability: 0.0
        cruise_speed_mps: [8.0, 9.0]
      scene: 0                          # even scenes lap a block; 2 and 4 are the replicates
      num_frames: 500
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
  heldout_scenes: []
slam:
  detector:
    exclude_recent: 200       # used frames (about 100 m): half a lap
    search_every: 1
    cooldown: 20
    similarity_threshold: 0.90  # the depth encoder's features (no ImageNet LoopNet weights)
