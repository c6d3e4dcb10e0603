# CL-SLAM with elastic weight consolidation on its generalizer. A preset: strategy=dual with the
# ewc add-on on its generalizer (conf/addon/ewc.yaml), e.g. for protocol.strategies=[dual_ewc];
# its options are strategy.addons.generalizer.ewc.<option>.
defaults:
  - dual
  - /addon@addons.generalizer.ewc: ewc
  - _self_
