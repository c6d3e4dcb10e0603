# Elastic weight consolidation on the adapting parameters (a CL baseline beyond the paper).
_target_: continual_slam.strategies.EwcStrategy
_partial_: true
ewc_lambda: 100.0           # weight of the quadratic penalty
fisher_decay: 1.0           # running Fisher: F <- decay * F + F_scene at each scene end
