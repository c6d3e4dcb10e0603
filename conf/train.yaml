# Continual deployment: python train.py [group=option ...]
defaults:
  - dataset: toy
  - stream: single
  - model: monodepth2
  - loss: self_supervised
  - strategy: dual
  - buffer: unbounded
  - slam: odometry
  - trainer: cpu
  - logger: wandb
  - experiment: null
  - _self_

task: adapt
seed: 0
init_state: null            # start from another run's state/ folder instead of model.weights

adaptation:
  update_cycles: 5          # c in the paper
  min_distance_m: 0.2       # skip frames until the robot drove this far
  freeze_encoders: true
  num_workers: 0            # DataLoader workers decoding frames ahead of the online loop
  optimizer:
    _target_: torch.optim.Adam
    _partial_: true
    lr: 1.0e-4
    betas: [0.9, 0.999]

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
