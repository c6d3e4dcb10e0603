# B_general with memory-aware synapses: a pull to earlier weights, weighted by the outputs'
# sensitivity. A preset: strategy=general with the mas add-on on its network
# (conf/addon/mas.yaml), e.g. for protocol.strategies=[general_mas]; its options are
# strategy.addons.network.mas.<option>.
defaults:
  - general
  - /addon@addons.network.mas: mas
  - _self_
