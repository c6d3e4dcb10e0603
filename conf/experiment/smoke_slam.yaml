# @package _global_
# A pipeline check, not a demonstration (about two minutes on 2 cores):
#   python train.py experiment=smoke_slam
# experiment=smoke through slam=gtsam, with the loop settings its 80-frame loop scene and barely
# trained networks need: the loop scene proposes, verifies and accepts its revisits and writes
# map.ply, map_reference.ply and the map and depth metrics. The numbers mean nothing (the
# networks are barely trained; the map holds a handful of points); `checks` makes the run fail
# unless a loop was accepted and the map has points. What loop closure buys: experiment=loop.
defaults:
  - smoke
  - override /slam: gtsam
checks:
  loops_accepted: 1           # some scene closed a loop
  map_points: 1               # and wrote a non-empty map.ply
slam:
  detector:
    exclude_recent: 30        # the default 250 exceeds the scene; one lap is 68 frames
    search_every: 1
    cooldown: 5
    similarity_threshold: 0.9 # the depth encoder's features (no ImageNet LoopNet weights) score
                              # true revisits 0.90-0.97 here, <= 0.84 elsewhere
  dense_map:
    # A barely trained DepthNet outputs a sigmoid disparity of about 0.5 everywhere, i.e. a depth
    # of 2 x model.depth_net.min_depth = 0.2 m, under the default near limit of 0.5 m (meant for
    # trained networks in metric scale, where nearer pixels are the ego vehicle or noise): every
    # pixel would be dropped and map.ply would be empty. Keep all the DepthNet can predict.
    min_depth_m: ${model.depth_net.min_depth}
