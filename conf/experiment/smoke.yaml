# @package _global_
# The whole pipeline in about a minute on tiny images: python train.py experiment=smoke
# (pre-training stage, every deployment scene, outputs and state; numbers are meaningless).
dataset:
  num_frames: 8
  height: 32
  width: 96
stream:
  num_frames: 16
  height: 32
  width: 96
pretraining:
  steps: 4
  batch_size: 2
  log_images_every_n_steps: 2
trainer:
  max_epochs: 1
  log_every_n_steps: 1
