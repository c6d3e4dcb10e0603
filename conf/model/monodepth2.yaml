# Monodepth2-style networks with separate ResNet-18 encoders (paper, supplementary A).
depth_net:
  _target_: continual_slam.networks.DepthNet
  num_scales: 4
  min_depth: 0.1
  max_depth: null
  encoder_weights_path: null    # local torchvision ResNet-18 state dict; random init when null
pose_net:
  _target_: continual_slam.networks.PoseNet
  encoder_weights_path: null
weights:                        # initial weights for both networks
  path: null
  format: native                # native (weights.pt) | clslam (authors' folder) | monodepth2
