# A preset for the protocol's strategy lists (protocol.strategies=[general_si]): strategy=general with
# the si add-on on its network (conf/addon/si.yaml); its options are
# strategy.addons.network.si.<option>.
defaults:
  - general
  - /addon@addons.network.si: si
  - _self_
