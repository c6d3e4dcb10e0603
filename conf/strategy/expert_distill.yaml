# B_expert distilled towards its own weights of the scene start, as learning without forgetting
# does. A preset: strategy=expert with the distill add-on on its network
# (conf/addon/distill.yaml), e.g. for protocol.strategies=[expert_distill]; its options are
# strategy.addons.network.distill.<option>.
defaults:
  - expert
  - /addon@addons.network.distill: distill
  - _self_
