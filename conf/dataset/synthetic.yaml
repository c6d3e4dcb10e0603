# One scene of the procedural synthetic world (continual_slam.synthetic), rendered once into a
# cache and read back through the KITTI odometry reader. Even scenes drive a loop.
_target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
environment: kitti_like     # `cslam list environments`, an environment YAML path, or a mapping
                            # of fields (base: NAME plus overrides; see conf/environment/)
scene: 0
num_frames: 200
height: null                # null: the environment's own camera size
width: null
cache_dir: null             # null: $XDG_CACHE_HOME/continual_slam/synthetic
