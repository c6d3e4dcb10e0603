# One scene of an Oxford RobotCar traversal in the official layout (continual_slam.data.robotcar).
# Defaults: the paper's scene r1. The paper's "frames 750-4750, every second frame" index the
# authors' undistorted copy of stereo/centre, which leaves out the first 1112 raw images (CL-SLAM
# datasets/robotcar.py, undistort_images); here frames are lines of stereo.timestamps, so r1 is
# 1862-5860 and r2 ("22100-26100") is 23212-27210, 2000 frames each with stride 2.
_target_: continual_slam.data.robotcar.RobotCarScene
root: ???                       # holds <traversal>/, models/ and extrinsics/ (from the SDK)
traversal: "2015-08-12-15-04-18"
first_frame: 1862               # first line of stereo.timestamps used (counted from 0)
last_frame: 5860                # last line used, inclusive (null: to the end)
stride: 2                       # every stride-th frame
height: 192
width: 640
resize_policy: crop             # crop: the centred 1280x384 window of the 1280x960 image (288 rows
                                # off top and bottom, bonnet included), then scaled; resize: squash
crop_bottom_px: 0               # rows cut off the bottom first (the bonnet); K is unchanged
undistort: true                 # remap with models/stereo_narrow_left_distortion_lut.bin
models_dir: null                # null: ROOT/models; relative paths are below root
extrinsics_dir: null            # null: ROOT/extrinsics (read only for ground truth)
rtk_path: "rtk/{traversal}/rtk.csv"  # RTK ground truth as its release unpacks, below root
                                     # ({traversal} substituted); null: no ground truth
environment: robotcar
