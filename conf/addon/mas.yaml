# Memory aware synapses (Aljundi et al. 2018): importance from the outputs' sensitivity
# (disparity and pose, no labels); one extra forward and backward pass per frame.
#   python train.py strategy=general +addon@strategy.addons.network.mas=mas
_target_: continual_slam.strategies.addons.MasAddon
mas_lambda: 1.0             # weight of the quadratic penalty
