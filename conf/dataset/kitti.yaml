# One sequence in the KITTI odometry layout (real KITTI, or a scene written by `cslam synth`).
_target_: continual_slam.data.kitti_odometry.KittiOdometrySequence
root: ???                   # the folder holding sequences/ and poses/
sequence: "06"
height: 192
width: 640
camera: auto                # auto (image_2, else image_0) | image_2 | image_0
speed_source: file          # file (sequences/XX/speed.txt) | poses (from ground truth and times)
environment: kitti
