# @package _global_
# The whole pipeline in about a minute on tiny images: python train.py experiment=smoke
# Pre-training stage, two deployment scenes of the paper's stream and a short loop scene (laps
# round one block, revisits from frame 68). The numbers mean nothing: the networks are barely
# trained. With the pose-graph backend (detection, verification, optimisation and the map on the
# loop scene): python train.py experiment=smoke_slam, which adds the loop settings this scene
# and untrained networks need (conf/experiment/smoke_slam.yaml).
dataset:
  num_frames: 8
  height: 32
  width: 96
stream:
  num_frames: 16
  height: 32
  width: 96
  cache_dir: null             # (defined here too, so the file also composes with pretrain.yaml)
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
      environment:            # laps round one 30 m block at 2 Hz: the first revisit at frame 68
        name: smoke_loop
        base: kitti_like
        block_length_m: [30.0, 31.0]
        street_width_m: [11.0, 11.5]
        fps: 2.0
        time_jitter_s: 0.0
        stop_probability: 0.0
        start_from_rest_probability: 0.0
        cruise_speed_mps: [8.0, 8.0]
      scene: 0
      num_frames: 80
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
  heldout_scenes:             # depth forgetting: other instances of the environments
    - &heldout_scene
      _target_: continual_slam.synthetic.dataset.SyntheticSceneDataset
      environment: cityscapes_like
      scene: 900
      num_frames: 8
      height: ${stream.height}
      width: ${stream.width}
      cache_dir: ${stream.cache_dir}
    - {<<: *heldout_scene, environment: kitti_like}
    - {<<: *heldout_scene, environment: robotcar_like}
pretraining:
  steps: 4
  batch_size: 2
  log_images_every_n_steps: 2
adaptation:
  update_cycles: 2
trainer:
  max_epochs: 1
  log_every_n_steps: 1
