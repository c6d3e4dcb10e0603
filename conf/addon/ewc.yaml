# Elastic weight consolidation (Kirkpatrick et al. 2017) on one learner of the strategy:
#   python train.py strategy=dual +addon@strategy.addons.generalizer.ewc=ewc
_target_: continual_slam.strategies.addons.EwcAddon
ewc_lambda: 100.0           # weight of the quadratic penalty
fisher_decay: 1.0           # running Fisher: F <- decay * F + F_scene at each scene end
mode: online                # online: one anchor, the running Fisher; separate: Kirkpatrick's
                            # anchor and Fisher per finished scene, their penalties summed
max_bytes: null             # separate: at most this many bytes of kept anchors and Fishers
                            # (the oldest scenes dropped first); null: all
