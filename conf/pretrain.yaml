# Offline self-supervised pre-training: python train.py --config-name pretrain
defaults:
  - dataset: toy
  - model: monodepth2
  - loss: self_supervised
  - trainer: cpu
  - logger: wandb
  - _self_
  - experiment: null        # last: an experiment overrides this file's values too

task: pretrain
seed: 0
resume: false               # true: continue from <hydra.run.dir>/checkpoints/last.ckpt if there

data:
  scenes:                   # one pre-training scene per entry, each merged into `dataset`
    - {seed: 0}
    - {seed: 1}
  batch_size: 18            # paper: 18 at 192x640
  num_workers: 0
  val_fraction: 0.0

optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-4
  betas: [0.9, 0.999]
  foreach: null             # torch's choice: the per-tensor loop on CPU (faster there), the
                            # foreach kernels on CUDA; the same arithmetic bit for bit

lr_scheduler:               # 1e-4 -> 1e-5 after 15 epochs
  _target_: torch.optim.lr_scheduler.StepLR
  _partial_: true
  step_size: 15
  gamma: 0.1

augmentation:               # the authors' (Monodepth2's); null: none (see train.yaml)
  _target_: continual_slam.data.augmentation.TripletAugmentation
  flip_probability: 0.5
  colour_jitter_probability: 0.5
  brightness: 0.2
  contrast: 0.2
  saturation: 0.2
  hue: 0.1

log_images_every_n_steps: 100
automask_warmup_steps: 300  # the first steps without the auto-mask (from random weights it can
                            # hide almost every pixel; see pretraining.* in train.yaml)

trainer:
  max_epochs: 25

hydra:
  callbacks:
    run_folder_lock:          # one process per run folder (continual_slam.run_lock)
      _target_: continual_slam.cli.hydra_callbacks.RunFolderLock
  run:
    dir: outputs/pretrain/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/pretrain/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
