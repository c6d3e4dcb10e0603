_target_: lightning.pytorch.Trainer
accelerator: gpu
devices: 1                  # GPUs per node; with strategy=ddp one rank each (nccl backend)
num_nodes: 1
strategy: auto              # ddp: Lightning's distributed data parallel
                            # (docs/scaling.md, "DDP pre-training")
max_epochs: 1
max_steps: -1
log_every_n_steps: 10
enable_progress_bar: true
enable_model_summary: false
callbacks: {}               # extra Lightning callbacks keyed by name, each with a _target_
