# Pure replay, the continual-learning literature's name for strategy=general (B_general): one
# network adapts on the online triplet plus one replayed triplet of every earlier environment and
# gives the odometry.
#
# An alias: it composes conf/strategy/general.yaml and changes nothing, so `strategy=replay` and
# `strategy=general` build the same strategy (options as general's, e.g. buffer=reservoir).
defaults:
  - general
  - _self_
