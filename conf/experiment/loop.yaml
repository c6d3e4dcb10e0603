# @package _global_
# Loop closure as a robot would drive it: python train.py experiment=loop
# One KITTI-like scene at KITTI's 10 Hz and speeds (8-9 m/s cruising, about 4.3 m/s through the
# corners, which the environment's lateral acceleration bounds, and one stop): a lap of a
# 40 m block (205 m, four right-angle corners) that comes back to its start and drives on
# (500 frames, 250-270 m), through the pose-graph backend. metrics.json compares the optimised
# path (ate_m) with the odometry alone (ate_m_odometry), the map after closure (map_fscore_50cm)
# with the odometry's (map_odometry_fscore_50cm), and the loops with the true revisits
# (loop_precision, loop_recall); docs/loop_closure.md has the committed runs.
# Pre-training as the main job's (cached and shared with it): two cityscapes_like scenes.
# (Two more cityscapes_like routes that turn a corner, at this scene's 10 Hz and speeds or at
# the city's own 17 Hz, made the 800 steps collapse to near-minimum depth and millimetre steps;
# docs/loop_closure.md.)
# A run takes about 7 min here after the pre-training.
defaults:
  - override /slam: gtsam
pretraining:
  seed: 0                   # replicates (seed=1, 2 with stream.scenes.0.scene=2, 4) share one
                            # pre-training, as the protocol's replicates do
stream:
  height: 32
  width: 96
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
