# DER++-style replay (Buzzega et al. 2020): samples stored with the learner's disparity and poses
# at storage time, replayed in its batch with a penalty on their drift.
#   python train.py strategy=expert +addon@strategy.addons.network.der=der
_target_: continual_slam.strategies.addons.DerAddon
buffer: ${buffer}           # the add-on's own buffer, built like the run's (in memory)
alpha: 0.3                  # weight of the drift penalty (DER++'s alpha)
replay_samples: 1           # stored samples added to each frame's batch
