# Online EWC (Schwarz et al. 2018): EWC with a decaying running Fisher.
#   python train.py strategy=general +addon@strategy.addons.network.online_ewc=online_ewc
_target_: continual_slam.strategies.addons.OnlineEwcAddon
ewc_lambda: 100.0
fisher_decay: 0.9           # gamma: F <- gamma * F + F_scene at each scene end
