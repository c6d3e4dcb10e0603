# Chain the odometry; no loop closure.
_target_: continual_slam.slam.OdometryBackend
