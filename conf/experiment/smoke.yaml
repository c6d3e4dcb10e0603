# @package _global_
# A run of seconds on tiny images: python train.py experiment=smoke
dataset:
  num_frames: 8
  height: 32
  width: 96
trainer:
  max_epochs: 1
  log_every_n_steps: 1
