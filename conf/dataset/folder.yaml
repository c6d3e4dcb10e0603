# A scene from your own camera: a folder of images with intrinsics, timestamps and speed
# (continual_slam.data.folder; docs/datasets.md, "Run on your own camera"). Paths are relative
# to root.
_target_: continual_slam.data.folder.FolderScene
root: ???                   # the scene folder
images: images              # folder of PNG / JPEG frames, in sorted file-name order
intrinsics: intrinsics.yaml # fx, fy, cx, cy (pixels, at the images' size); optional width, height
times: times.txt            # one timestamp in seconds per image; null: use fps
fps: null                   # constant frame rate (timestamps i / fps) when times is null
speed: speed.csv            # rows timestamp_s,speed_mps (header allowed), interpolated to the
                            # images' times, must cover them; null: use speed_mps
speed_mps: null             # constant speed in m/s when speed is null
poses: null                 # optional ground truth: camera-to-world 3x4 per image (KITTI format)
height: 192                 # output size; null: the images' size
width: 640
resize_policy: resize       # resize (each axis on its own) | crop (centred, keeps the aspect)
environment: own_camera     # the domain label (replay keeps one share per label)
scene_name: null            # null: the folder's name
first_frame: 0              # the images used: first_frame..last_frame (inclusive), every stride-th
last_frame: null
stride: 1
