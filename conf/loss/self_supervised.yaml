# L = L_pr + gamma L_sm + lambda L_vel (paper, eq. 5 and supplementary A).
_target_: continual_slam.losses.SelfSupervisedLoss
ssim_weight: 0.85               # alpha
smoothness_weight: 0.001        # gamma, divided by 2^scale
velocity_weight: 0.05           # lambda
velocity_reduction: mean        # over the two source frames, as the authors' code (CL-SLAM
                                # 4ac27f6); sum: twice the weight (earlier versions of this project)
automask: true
num_scales: 4
min_depth: ${model.depth_net.min_depth}
max_depth: ${model.depth_net.max_depth}
identity_noise_std: 1.0e-5
