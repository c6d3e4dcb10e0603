# Distillation from the learner as it was at scene start (LwF-style, Li and Hoiem 2016):
# disparity and pose towards a frozen teacher; one teacher pass per frame.
#   python train.py strategy=expert +addon@strategy.addons.network.distill=distill
_target_: continual_slam.strategies.addons.DistillAddon
weight: 1.0                 # w: weight of the distillation term
