# Keep every online triplet (the paper). Samples hold the images (PNG), never file paths.
_target_: continual_slam.buffers.UnboundedBuffer
capacity: null              # samples; null = no limit
max_bytes: null             # byte budget of stored samples; null = no limit
storage: memory             # memory | disk (disk: files under storage_dir)
storage_dir: null
seed: ${seed}
