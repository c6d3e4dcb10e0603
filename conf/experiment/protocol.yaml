# @package _global_
# The paper's evaluation protocol on the synthetic world: python train.py experiment=protocol
# c = stream.pretraining_scenes (cityscapes_like); k1, k2 and r1, r2 are KITTI-like and
# RobotCar-like scenes. Every strategy is deployed over the 8 streams of Table 3 (shared
# prefixes run once: 6 runs, 8 scenes per strategy), then tables/{errors,aq,rq,update_cycles}
# .{md,csv} (Tables 3-6), figures/retention_{trajectory,error}.png (Fig. 5, 6), protocol.json.
# Run time: 59 min 14 s on the project's 2-core CPU machine (peak RSS 3.4 GB): pre-training 630 s,
# then the four strategies' 32 scene deployments and the 11 extra ablation ones. A stopped protocol
# resumes with hydra.run.dir=<its folder>: finished scenes are not run again.
# Real data: experiment=protocol_real (KITTI 09, 10, RobotCar, Cityscapes; the devkit's lengths).
pretraining:                # c: 1000 steps; the first 300 without the auto-mask (from random
  steps: 1000               # weights it otherwise hides almost every pixel and the networks
  automask_warmup_steps: 300  # escape to infinite depth with a constant pose)
stream:
  num_frames: 100            # 35-45 m per scene
  height: 48
  width: 160
protocol:
  pretraining: c            # stream.pretraining_scenes, as named in the streams
  scenes:                   # the deployment scenes by name, each a dataset config
    # Scenes this CPU can afford are short: these variants cruise from the first frame, and
    # RobotCar runs at 8 Hz (the paper takes every second RobotCar frame)
    k1:
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: &kitti
        name: kitti_like_cruising
        base: kitti_like
        start_from_rest_probability: 0.0
        stop_probability: 0.0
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
  # The scenes drive 35-45 m, the devkit's segments are 100-800 m: the same rule, shorter.
  segment_lengths_m: [5, 10, 15, 20, 25, 30]
  retention_figure:         # Fig. 5 and 6: the last scene of this stream
    stream: [k1, r1, k2]
    frames: 100             # Fig. 6 shows frames up to this index (paper: the first 150)
  ablation:                 # Table 6 (paper: c = 1..6 on c -> k1 and c -> k2)
    strategy: dual
    update_cycles: [1, 2, 3, 4, 5, 6]
    streams: [[k1], [k2]]
