# A preset for the protocol's strategy lists (protocol.strategies=[general_der]): strategy=general with
# the der add-on on its network (conf/addon/der.yaml); its options are
# strategy.addons.network.der.<option>.
defaults:
  - general
  - /addon@addons.network.der: der
  - _self_
