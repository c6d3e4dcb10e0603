# B_offline: fixed weights while driving, offline training on the replay buffer after each scene.
_target_: continual_slam.strategies.OfflineStrategy
_partial_: true
loss: ${loss}               # the run's self-supervised objective
offline_steps: 200          # updates after each scene
offline_batch_size: 4       # triplets per update, sampled from every environment in the buffer
seed: ${seed}
