# Weights & Biases, offline unless WANDB_MODE=online: `wandb sync <run dir>` uploads later.
wandb:
  _target_: continual_slam.deploy.wandb_logger.WandbLogger
  project: continual_slam
  name: null
  save_dir: ${hydra:runtime.output_dir}
  offline: null              # null: WANDB_MODE decides (offline when unset); true / false force it
  log_model: false
