# One sequence in the KITTI odometry layout (real KITTI, or a scene written by `cslam synth`).
_target_: continual_slam.data.kitti_odometry.KittiOdometrySequence
root: ???                   # the folder holding sequences/ and poses/
sequence: "06"
height: 192
width: 640
resize_policy: resize       # resize (each axis on its own) | crop (centred, keeps the aspect)
camera: auto                # auto (image_2, else image_0) | image_2 | image_0
speed_source: file          # file: sequences/XX/speed.txt (cslam synth writes one)
                            # poses: derived from ground truth and times (not a sensor)
                            # oxts: KITTI raw GPS/IMU velocities, sequences 00-10 except 03
raw_root: null              # for oxts: the KITTI raw folder holding 2011_09_30/, 2011_10_03/
depth_root: null            # KITTI annotated depth (drive folders, e.g. train/); null: depth/*.npy
first_frame: 0              # the frames used: first_frame..last_frame (inclusive), every stride-th
last_frame: null            # null: the sequence's last frame
stride: 1
environment: kitti
