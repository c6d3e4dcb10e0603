# Frozen, the continual-learning literature's name for strategy=fixed (B_fixed): the pre-trained
# weights give the odometry and are never adapted.
#
# An alias: it composes conf/strategy/fixed.yaml and changes nothing, so `strategy=frozen` and
# `strategy=fixed` build the same strategy.
defaults:
  - fixed
  - _self_
