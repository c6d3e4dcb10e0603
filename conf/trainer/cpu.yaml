_target_: lightning.pytorch.Trainer
accelerator: cpu
devices: 1
max_epochs: 1
max_steps: -1
log_every_n_steps: 10
enable_progress_bar: true
enable_model_summary: false
