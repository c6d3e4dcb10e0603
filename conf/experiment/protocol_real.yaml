# @package _global_
# The paper's real experiment (Tables 2-5, Fig. 5 and 6) on the datasets on your disk:
#   python train.py experiment=protocol_real data_roots.kitti=/path/to/kitti_odometry \
#       data_roots.kitti_raw=/path/to/kitti_raw data_roots.robotcar=/path/to/robotcar \
#       data_roots.cityscapes=/path/to/cityscapes [model.weights.path=W.pt]
# c = Cityscapes sequences (pre-training; or give model.weights.path and the Cityscapes
# triplets only seed the replay buffer), k1, k2 = KITTI 09, 10 (speed from the raw OXTS; use
# protocol.scenes.k1.speed_source=poses without KITTI raw), r1, r2 = RobotCar
# 2015-08-12-15-04-18 (the paper's frames 750-4750 and 22100-26100 of the authors' copy, every
# second frame; see conf/dataset/robotcar.yaml for the numbering). 192x640 as in the paper; the
# devkit's segment lengths. At ~2-10 s per frame on a CPU this takes days: use a GPU
# (trainer=gpu). A stopped protocol resumes with hydra.run.dir=<its folder>.
# Replicates: each scene name is one fixed recording here, with no other instance, so
# replicate_scenes is empty and replicates vary only the adaptation seed (seed + r) on the same
# scenes (protocol.json: "replicates_vary": "seed"); protocol.replicates=3 runs three seeds.
defaults:
  - /protocol: base          # typed: continual_slam.deploy.protocol_options.ProtocolOptions
  - override /slam: odometry  # the tables measure the odometry, as the paper's, without loops
  - override /hydra/sweeper: protocol_units  # -m: one job per unit (cli/fanout.py)
outputs:
  frames: false             # many runs: no per-frame pictures (cslam view shows the paths)
data_roots:
  kitti: ???
  kitti_raw: null
  robotcar: ???
  cityscapes: ???
pretraining:
  steps: 20000              # the paper pre-trains for 25 epochs on Cityscapes
  batch_size: 8
  automask_warmup_steps: 1000
stream:
  height: 192
  width: 640
  heldout_scenes: []          # the synthetic held-out scenes of stream=paper match none of
                              # these environments (KITTI's annotated depth: dataset.depth_root)
  pretraining_scenes:
    - _target_: continual_slam.data.cityscapes.CityscapesSequences
      root: ${data_roots.cityscapes}
      split: train
      height: ${stream.height}
      width: ${stream.width}
      resize_policy: crop
      crop_bottom_fraction: 0.25
      environment: cityscapes
protocol:
  pretraining: c
  replicates: 1
  replicate_pretraining: false
  prune_states: true            # delete a run's strategy.pt once no run is left to continue from it
  replicate_scenes: []      # no other instances: replicates differ only in the seed
  reference_strategy: dual
  scenes:
    k1: &kitti
      _target_: continual_slam.data.kitti_odometry.KittiOdometrySequence
      root: ${data_roots.kitti}
      sequence: "09"
      height: ${stream.height}
      width: ${stream.width}
      speed_source: oxts
      raw_root: ${data_roots.kitti_raw}
      environment: kitti
    k2:
      <<: *kitti
      sequence: "10"
    r1: &robotcar
      _target_: continual_slam.data.robotcar.RobotCarScene
      root: ${data_roots.robotcar}
      traversal: "2015-08-12-15-04-18"
      first_frame: 1862
      last_frame: 5860
      stride: 2
      height: ${stream.height}
      width: ${stream.width}
      resize_policy: crop
      undistort: true
      rtk_path: "rtk/{traversal}/rtk.csv"
      environment: robotcar
    r2:
      <<: *robotcar
      first_frame: 23212
      last_frame: 27210
  adaptation_scenes: [k1, r1]
  retention_sequence: [k1, r1, k2, r2]
  strategies: [dual, expert, general, fixed]
  segment_lengths_m: [100, 200, 300, 400, 500, 600, 700, 800]
  retention_figure:
    stream: [k1, r1, k2]
    frames: 150             # the paper's Fig. 6
  ablation:
    replicates: 1
    strategy: dual
    update_cycles: [1, 2, 3, 4, 5, 6]
    streams: [[k1], [k2]]
