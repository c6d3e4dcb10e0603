# Learning without forgetting: distillation towards the weights the scene started with.
_target_: continual_slam_lwf.strategy.LwfStrategy
_partial_: true
distillation_weight: 1.0    # weight of the L1 distillation on scale-0 disparity and both poses
