# CoVIO-style: admit only samples unlike every stored one; evict the most redundant.
_target_: continual_slam.buffers.DiversityBuffer
capacity: 100               # samples (CoVIO: 100)
max_bytes: 2000000000
similarity_threshold: 0.95  # cosine similarity of mean-pooled depth-encoder features
storage: memory
storage_dir: null
seed: ${seed}
