# Built by the run with the initial networks, optimiser and buffer (see strategies/base.py).
_target_: continual_slam.strategies.FixedStrategy
_partial_: true
