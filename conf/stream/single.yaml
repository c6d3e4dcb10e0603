# One scene: the `dataset` config as it stands, with no pre-training stage.
pretraining_scenes: []
scenes:
  - ${dataset}
