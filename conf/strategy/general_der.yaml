# B_general with DER++: replayed samples also pulled towards the outputs stored with them. A
# preset: strategy=general with the der add-on on its network (conf/addon/der.yaml), e.g. for
# protocol.strategies=[general_der]; its options are strategy.addons.network.der.<option>.
defaults:
  - general
  - /addon@addons.network.der: der
  - _self_
