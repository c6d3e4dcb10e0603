# The paper's deployment order over the synthetic world: c -> k1 -> r1 -> k2 -> r2, with c
# (cityscapes_like) the pre-training stage. Scene length and image size are set once here for
# every scene.
num_frames: 100
height: 64
width: 192
cache_dir: null             # null: $XDG_CACHE_HOME/continual_slam/synthetic
pretraining_scenes:         # c: the pre-training environment (paper: Cityscapes)
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: cityscapes_like
    scene: 1
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
  - _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
    environment: cityscapes_like
    scene: 3
    num_frames: ${stream.num_frames}
    height: ${stream.height}
    width: ${stream.width}
    cache_dir: ${stream.cache_dir}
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
