# The paper's deployment order over the synthetic world: k1 -> r1 -> k2 -> r2 (after pre-training
# on cityscapes_like). Scene length and image size are set once here for all four scenes.
num_frames: 150
height: 64
width: 192
cache_dir: null             # null: $XDG_CACHE_HOME/continual_slam/synthetic
scenes:
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: kitti_like
    scene: 0
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: robotcar_like
    scene: 0
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: kitti_like
    scene: 1
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: robotcar_like
    scene: 1
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
