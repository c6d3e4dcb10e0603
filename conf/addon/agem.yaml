# A-GEM (Chaudhry et al. 2019) on a replaying learner: it adapts on the online triplet alone,
# and each gradient is projected so that the self-supervised loss on the replayed triplets of
# its batch does not increase (one more backward pass per update cycle).
#   python train.py strategy=general +addon@strategy.addons.network.agem=agem
_target_: continual_slam.strategies.addons.AGemAddon
project: true               # false: the online loss alone without the projection (an ablation)
