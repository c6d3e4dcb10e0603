# @package _global_
# The paper's evaluation protocol on the synthetic world, replicated:
#   python train.py experiment=protocol
# c = stream.pretraining_scenes (cityscapes_like); k1, k2 and r1, r2 are KITTI-like and
# RobotCar-like scenes. Every strategy is deployed over the 8 streams of Table 2 (shared
# prefixes run once: 6 runs, 8 scenes per strategy and replicate), then
# tables/{errors,aq,rq,differences,update_cycles}.{md,csv} (Tables 2-5 as mean ± std over the
# replicates, AQ / RQ with 95 % intervals, dual minus each baseline paired per replicate),
# figures/retention_{trajectory,error}.png (Fig. 5, 6, every replicate) and protocol.json
# (every raw number, the git commit, the resolved config).
# Size: 32x96, 100 frames (31-40 m per scene). Measured on the project's 2-core CPU machine
# (first run, mostly beside other jobs): pre-training 24 min, one replicate of the four
# strategies roughly 25-35 min alone, so three replicates take 1.5-2 h (docs/protocol.md "Size and
# time"); Table 5 runs on replicate 0 only. experiment=protocol_48x160 keeps the size of
# the earlier single run (59 min for one replicate then).
# A stopped protocol resumes with hydra.run.dir=<its folder>: finished scenes are not run again.
# Real data: experiment=protocol_real (KITTI 09, 10, RobotCar, Cityscapes; the devkit's lengths).
defaults:
  - /protocol: base          # typed: continual_slam.deploy.protocol_options.ProtocolOptions
  - override /slam: odometry  # the tables measure the odometry, as the paper's, without loops
  - override /hydra/sweeper: protocol_units  # -m: one job per unit (cli/fanout.py)
pretraining:                # c: 1000 steps; the first 300 without the auto-mask (from random
  steps: 1000               # weights it otherwise hides almost every pixel and the networks
  automask_warmup_steps: 300  # escape to infinite depth with a constant pose)
outputs:
  frames: false             # hundreds of runs: no per-frame pictures (cslam view still shows
                            # every run's paths)
stream:
  num_frames: 100            # 31-40 m per scene
  height: 32
  width: 96
protocol:
  pretraining: c            # stream.pretraining_scenes, as named in the streams
  # Replicate r deploys other instances of every scene (another street and route) with the
  # adaptation seed `seed + r`: replicate_scenes[r] gives the scene index of each name (it
  # replaces protocol.scenes.<name>.scene; a mapping instead of an index is merged into the
  # scene's config). Entries past `replicates` are unused, so up to 5 replicates need no
  # edit. Every listed instance turns: its heading changes by 60 deg or more (75-90 here, one
  # corner of the route; tests/evaluation/test_protocol_scenes.py checks it, protocol.json
  # records each scene's heading_change_deg). An empty list keeps protocol.scenes as they are,
  # so replicates differ only in the seed.
  replicates: 3
  replicate_pretraining: false  # true: pre-train per replicate with its seed (else shared)
  prune_states: true            # delete a run's strategy.pt once no run is left to continue from it
  replicate_scenes:
    - {k1: 0, r1: 0, k2: 1, r2: 2}
    - {k1: 4, r1: 4, k2: 6, r2: 8}
    - {k1: 14, r1: 10, k2: 18, r2: 12}
    - {k1: 20, r1: 14, k2: 24, r2: 16}
    - {k1: 31, r1: 18, k2: 34, r2: 19}
  reference_strategy: dual  # the paired-difference table: this strategy minus each other one
  scenes:                   # the deployment scenes by name, each a dataset config
    # Scenes this CPU can afford are short: these variants cruise from the first frame,
    # RobotCar runs at 8 Hz (the paper takes every second RobotCar frame), and KITTI-like
    # blocks are 30-45 m (the base's 55-95 m give no corner within 100 frames)
    k1:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: &kitti
        name: kitti_like_cruising
        base: kitti_like
        start_from_rest_probability: 0.0
        stop_probability: 0.0
        block_length_m: [30.0, 45.0]
      scene: 0                # replaced per replicate by replicate_scenes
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
  # The scenes drive 35-45 m, the devkit's segments are 100-800 m: the same rule, shorter.
  segment_lengths_m: [5, 10, 15, 20, 25, 30]
  retention_figure:         # Fig. 5 and 6: the last scene of this stream
    stream: [k1, r1, k2]
    frames: 100             # Fig. 6 shows frames up to this index (paper: the first 150)
  ablation:                 # Table 5 (paper: c = 1..6 on c -> k1 and c -> k2)
    replicates: 1           # on the first N replicates only (null: all; 0: no Table 5)
    strategy: dual
    update_cycles: [1, 2, 3, 4, 5, 6]
    # rows with adaptive update cycles (at most adaptation.update_cycles), one per
    # adaptation.adaptive_cycles.min_relative_decrease; experiment=update_cycles runs them
    adaptive_thresholds: []
    streams: [[k1], [k2]]
