# A preset for the protocol's strategy lists (protocol.strategies=[expert_distill]): strategy=expert with
# the distill add-on on its network (conf/addon/distill.yaml); its options are
# strategy.addons.network.distill.<option>.
defaults:
  - expert
  - /addon@addons.network.distill: distill
  - _self_
