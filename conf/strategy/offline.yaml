# B_offline: fixed weights while driving, offline training on the replay buffer after each scene
# (on the online updates' loss, which the run gives it: deploy.adapt.loss_argument).
_target_: continual_slam.strategies.OfflineStrategy
_partial_: true
offline_steps: 200          # updates after each scene
offline_batch_size: 4       # triplets per update, sampled from every environment in the buffer
seed: ${seed}
