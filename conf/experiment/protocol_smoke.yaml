# @package _global_
# The whole evaluation protocol on tiny scenes, for tests: python train.py experiment=protocol_smoke
# Every strategy over the 8 streams of Table 2 (shared prefixes run once: 6 runs, 8 scenes per
# strategy), in two replicates so the statistics run (mean ± std, t intervals, paired
# differences), Tables 2-5, Fig. 5 and 6 and protocol.json; the numbers are meaningless.
# About 5 min on 2 CPU cores (a single replicate measured 2 min 25 s with OMP_NUM_THREADS=1).
defaults:
  - override /slam: odometry  # the tables measure the odometry, as the paper's, without loops
stream:
  num_frames: 16
  height: 32
  width: 96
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
  pretraining: c            # stream.pretraining_scenes, as named in the streams
  replicates: 2             # replicate r: these scene indices, seed + r (see protocol.yaml)
  replicate_pretraining: false
  prune_states: true            # delete a run's strategy.pt once no run is left to continue from it
  replicate_scenes:
    - {k1: 0, r1: 0, k2: 1, r2: 1}
    - {k1: 2, r1: 2, k2: 3, r2: 3}
  reference_strategy: dual
  scenes:                   # the deployment scenes by name, each a dataset config
    # 16 frames from rest would hardly move: these variants cruise from the first frame, and
    # RobotCar runs at 8 Hz (the paper takes every second RobotCar frame)
    k1:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: &kitti
        name: kitti_like_cruising
        base: kitti_like
        start_from_rest_probability: 0.0
        stop_probability: 0.0
        block_length_m: [30.0, 45.0]
      scene: 0
      num_frames: ${stream.num_frames}
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
    r1:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: &robotcar
        name: robotcar_like_cruising
        base: robotcar_like
        fps: 8.0
        start_from_rest_probability: 0.0
        stop_probability: 0.0
      scene: 0
      num_frames: ${stream.num_frames}
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
    k2:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: *kitti
      scene: 1
      num_frames: ${stream.num_frames}
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
    r2:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: *robotcar
      scene: 1
      num_frames: ${stream.num_frames}
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
  adaptation_scenes: [k1, r1]           # AQ: c -> every ordering of these
  retention_sequence: [k1, r1, k2, r2]  # RQ: the prefixes revisiting an environment
  strategies: [dual, expert, general, fixed]
  segment_lengths_m: [1, 2, 3]          # the scenes drive 4-15 m
  retention_figure:         # Fig. 5 and 6: the last scene of this stream
    stream: [k1, r1, k2]
    frames: 16              # Fig. 6 shows frames up to this index
  ablation:                 # Table 5: `strategy` with each update-cycle count on each stream
    replicates: 1           # on replicate 0 only
    strategy: dual
    update_cycles: [1, 2]
    streams: [[k1]]
