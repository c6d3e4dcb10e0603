# A minimal in-memory street with exact depth and poses (continual_slam.data.toy).
_target_: continual_slam.data.toy.ToyScene
num_frames: 24
height: 64
width: 192
fps: 10.0
mean_speed_mps: 8.0
seed: 0
environment: toy
boxes_dir: null             # optional dynamic-object boxes, NNNNNN.txt per frame
