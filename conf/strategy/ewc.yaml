# B_expert with elastic weight consolidation on its network (a CL baseline beyond the paper). A
# preset: strategy=expert with the ewc add-on on its network (conf/addon/ewc.yaml), e.g. for
# protocol.strategies=[ewc]; its options are strategy.addons.network.ewc.<option>.
defaults:
  - expert
  - /addon@addons.network.ewc: ewc
  - _self_
