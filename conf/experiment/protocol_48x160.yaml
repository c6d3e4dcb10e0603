# @package _global_
# experiment=protocol at the size of the earlier single-replicate run: 48x160, 100 frames.
#   python train.py experiment=protocol_48x160 [protocol.replicates=1]
# The same scenes, replicates and settings as experiment=protocol (the scene instances' routes
# do not depend on the image size), only larger images. Run time on the project's 2-core CPU
# machine: 59 min for one replicate with Table 5 (measured, before the loss rewrite), so about
# 2.5 h for the default three replicates with Table 5 on replicate 0.
defaults:
  - protocol
  - _self_
stream:
  height: 48
  width: 160
