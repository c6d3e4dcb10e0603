# B_expert with elastic weight consolidation on its network (a CL baseline beyond the paper): a
# preset composed of strategy=expert and the ewc add-on (conf/addon/ewc.yaml); its options are
# strategy.addons.network.ewc.ewc_lambda and .fisher_decay.
defaults:
  - expert
  - /addon@addons.network.ewc: ewc
  - _self_
