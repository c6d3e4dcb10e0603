# The paper's deployment order over the synthetic world: c -> k1 -> r1 -> k2 -> r2, with c
# (cityscapes_like) the pre-training stage. Scene length and image size are set once here for
# every scene. Every scene drives on from its first frame (no start from rest, no stops) and
# turns a corner (the instances are chosen for it: 31-37 m and 77-90 degrees per deployment
# scene; tests/evaluation/test_protocol_scenes.py checks it from the routes), so that scale, rotation and
# drift all show.
num_frames: 100
height: 32
width: 96
cache_dir: null             # null: $XDG_CACHE_HOME/continual_slam/synthetic
pretraining_scenes:         # c: the pre-training environment (paper: Cityscapes)
  - &cityscapes_scene
    _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: cityscapes_like
    scene: 1
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - {<<: *cityscapes_scene, scene: 3}
scenes:
  - &kitti_scene
    _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment:
      name: kitti_like_cruising
      base: kitti_like
      block_length_m: [30.0, 45.0]  # the base's 55-95 m blocks give no corner in 100 frames
      start_from_rest_probability: 0.0
      stop_probability: 0.0
    scene: 0
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - &robotcar_scene
    _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment:
      name: robotcar_like_cruising
      base: robotcar_like
      fps: 8.0                # the paper takes every second RobotCar frame
      start_from_rest_probability: 0.0
      stop_probability: 0.0
    scene: 0
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - {<<: *kitti_scene, scene: 1}
  - {<<: *robotcar_scene, scene: 2}
heldout_scenes:             # depth forgetting (evaluation.depth): other instances of each
                            # environment, never trained on; evaluation.depth.heldout_frames of
                            # each are scored before the first scene and after every scene
  - {<<: *cityscapes_scene, scene: 900, num_frames: 40}
  - {<<: *kitti_scene, scene: 900, num_frames: 40}
  - {<<: *robotcar_scene, scene: 900, num_frames: 40}
