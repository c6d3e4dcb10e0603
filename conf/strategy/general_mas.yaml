# A preset for the protocol's strategy lists (protocol.strategies=[general_mas]): strategy=general with
# the mas add-on on its network (conf/addon/mas.yaml); its options are
# strategy.addons.network.mas.<option>.
defaults:
  - general
  - /addon@addons.network.mas: mas
  - _self_
