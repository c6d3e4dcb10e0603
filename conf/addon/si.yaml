# Synaptic intelligence (Zenke et al. 2017): importance from the loss's path integral.
#   python train.py strategy=general +addon@strategy.addons.network.si=si
_target_: continual_slam.strategies.addons.SiAddon
si_c: 1.0                   # c: weight of the quadratic penalty
xi: 0.001                   # damping of the importance's denominator (Delta^2 + xi)
