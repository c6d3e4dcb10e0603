# B_general trained on the online triplet alone, its replayed triplets in the batch but never
# constraining the step: A-GEM without its projection, the ablation that separates A-GEM's two
# effects. A preset: strategy=general with the agem add-on on its network, project=false, e.g.
# for protocol.strategies=[general_agem_unprojected].
defaults:
  - general
  - /addon@addons.network.agem: agem
  - _self_
addons:
  network:
    agem:
      project: false
