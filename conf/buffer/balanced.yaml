# Equal share per environment within the capacity.
_target_: continual_slam.buffers.BalancedBuffer
capacity: 1000              # samples
max_bytes: 2000000000       # byte budget of stored samples
storage: memory             # memory | disk (disk: files under storage_dir)
storage_dir: null
seed: ${seed}
