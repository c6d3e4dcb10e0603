# Weights & Biases, offline by default: `wandb sync <run dir>` uploads later.
wandb:
  _target_: continual_slam.deploy.wandb_logger.WandbLogger
  project: continual_slam
  name: null
  save_dir: ${hydra:runtime.output_dir}
  offline: true
  log_model: false
