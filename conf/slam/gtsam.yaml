# Pose-graph SLAM (paper sec. 4): LoopNet place recognition, PoseNet loop transforms verified
# photometrically, a gtsam pose graph optimised at every accepted loop, and a dense map.
# Frame counts below are *used* frames (after adaptation.min_distance_m).
_target_: continual_slam.slam.GtsamBackend
# torchvision mobilenet_v3_small ImageNet state dict (e.g. mobilenet_v3_small-047dcff4.pth), read
# locally, never downloaded; null: the depth encoder's pooled layer-4 features (a warning is
# logged; similarity_threshold was chosen for LoopNet and may need tuning for them).
loopnet_weights_path: null
ply_binary: true            # map.ply as binary little-endian (false: ASCII, about 3x larger)

detector:
  _target_: continual_slam.slam.LoopDetector
  similarity_threshold: 0.99  # cosine similarity of the descriptors that proposes a loop (authors)
  exclude_recent: 250         # frames just before the current one that are never candidates
  search_every: 5             # search on every 5th frame only (authors)
  cooldown: 150               # no search for this many frames after an accepted loop (authors)

verifier:
  _target_: continual_slam.slam.PhotometricVerifier
  # The warped earlier image's mean 0.85 SSIM + 0.15 L1 error is held against
  #   relative: max_error_ratio x the scene's odometry-step error (running median of the last
  #             reference_window steps, warped with the same DepthNet and PoseNet): a loop must
  #             explain the later image as well as the previous frame does (README "Loop
  #             closure" measures it), or
  #   absolute: max_photometric_error, whatever the networks.
  threshold: relative
  max_error_ratio: 1.05
  max_photometric_error: 0.15
  reference_window: 20        # odometry steps (keyframes and candidate frames) in the median
  min_overlap: 0.5            # fraction of later-frame pixels that must land in the earlier image
  max_translation_m: 10.0     # longer loop transforms are not believed

pose_graph:
  _target_: continual_slam.slam.PoseGraph
  _partial_: true             # one fresh graph per scene
  # Sigmas in gtsam Pose3 tangent order: rotation about camera x, y, z (rad), then translation
  # along x right, y down, z forward (m).
  odometry_sigmas: [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]   # one odometry step
  loop_sigmas: [0.02, 0.02, 0.02, 0.2, 0.2, 0.2]       # one loop edge (authors: half the
                                                       # odometry information)
  prior_sigmas: [1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6, 1.0e-6]  # the first camera is the world
  robust_kernel: huber        # loop edges: huber, cauchy or none (Gaussian)
  robust_threshold: 3.5       # on the edge's 6-d Mahalanobis norm; ~ sqrt(chi2_6(0.95))
  optimizer: isam2            # isam2 (incremental) or lm (Levenberg-Marquardt on the whole graph)
  isam2_updates: 3            # iSAM2 relinearisation passes per accepted loop
  lm_max_iterations: 100

dense_map:
  _target_: continual_slam.slam.DenseMap
  keyframe_every: 5           # every 5th used frame's depth goes into the map
  voxel_size_m: 0.2           # one point per voxel, per keyframe and in the written map
  min_depth_m: 0.5            # closer and farther pixels are left out (far: sky, unreliable depth)
  max_depth_m: 30.0
  max_points: 2000000         # all keyframes together; beyond it every cloud is thinned by half
