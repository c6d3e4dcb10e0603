# One scene: the `dataset` config as it stands.
scenes:
  - ${dataset}
