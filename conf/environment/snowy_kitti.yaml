# An example user-defined synthetic environment: the KITTI-like suburb under snow.
# Use it with `python train.py dataset=synthetic +environment@dataset.environment=snowy_kitti`
# or `cslam synth --env conf/environment/snowy_kitti.yaml ...`. Any field of
# continual_slam.synthetic.environments.EnvironmentSpec may be overridden; `name` labels (and
# seeds) the scenes, so give every environment its own.
name: snowy_kitti
base: kitti_like
description: KITTI-like suburb under fresh snow, low winter sun
lot_colour: [0.90, 0.92, 0.95]
sidewalk_colour: [0.82, 0.83, 0.86]
road_colour: [0.48, 0.48, 0.50]
foliage_colour: [0.55, 0.60, 0.55]
sky_zenith_colour: [0.55, 0.65, 0.80]
sky_horizon_colour: [0.85, 0.88, 0.92]
sun_elevation_deg: 12.0
sun_intensity: 0.6
ambient_intensity: 0.7
exposure: 0.95
