# A preset for the protocol's strategy lists (protocol.strategies=[general_agem]): strategy=general with
# the agem add-on on its network (conf/addon/agem.yaml); its options are
# strategy.addons.network.agem.<option>.
defaults:
  - general
  - /addon@addons.network.agem: agem
  - _self_
