# B_general with synaptic intelligence: a pull to earlier weights, weighted by the loss's path
# integral. A preset: strategy=general with the si add-on on its network (conf/addon/si.yaml),
# e.g. for protocol.strategies=[general_si]; its options are strategy.addons.network.si.<option>.
defaults:
  - general
  - /addon@addons.network.si: si
  - _self_
