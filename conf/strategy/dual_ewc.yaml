# A preset for the protocol's strategy lists (protocol.strategies=[dual_ewc]): strategy=dual with
# the ewc add-on on its generalizer (conf/addon/ewc.yaml); its options are
# strategy.addons.generalizer.ewc.<option>.
defaults:
  - dual
  - /addon@addons.generalizer.ewc: ewc
  - _self_
