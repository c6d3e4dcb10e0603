# B_general with A-GEM: the online gradient projected so as not to raise the replayed triplets'
# loss. A preset: strategy=general with the agem add-on on its network (conf/addon/agem.yaml),
# e.g. for protocol.strategies=[general_agem]; its options are
# strategy.addons.network.agem.<option>.
defaults:
  - general
  - /addon@addons.network.agem: agem
  - _self_
