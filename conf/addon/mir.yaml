# Maximally interfered retrieval (Aljundi et al. 2019) on a replaying learner: per earlier
# environment, of `candidates` stored triplets the one whose loss a virtual step on the online
# triplet raises most is replayed (one more forward and backward pass, and two forward passes
# over the candidates, per frame).
#   python train.py strategy=general +addon@strategy.addons.network.mir=mir
_target_: continual_slam.strategies.addons.MirAddon
candidates: 3               # stored triplets sampled per earlier environment
virtual_lr: 1.0e-4          # size of the virtual gradient step
score_dtype: float64        # the step and the candidates' losses: float64, or float32 (cheaper, rounded)
seed: 0                     # the draws' random generator
