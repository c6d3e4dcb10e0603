# A scene from a video file (continual_slam.data.video; docs/live.md): anything OpenCV's
# VideoCapture decodes. Side files are relative to the video's folder.
_target_: continual_slam.data.video.VideoScene
path: ???                   # the video file (a live camera: cslam live --camera N)
intrinsics: intrinsics.yaml # fx, fy, cx, cy (pixels, at the video's frame size); optional width, height
times: container            # container: each frame's position in the file; fps: i / fps
fps: null                   # with times=fps; null: the container's frame rate
speed: speed.csv            # rows timestamp_s,speed_mps on the video's clock, interpolated to the
                            # frames' times, must cover them; null: use speed_mps
speed_mps: null             # constant speed in m/s when speed is null
poses: null                 # optional ground truth: camera-to-world 3x4 per video frame (KITTI)
height: 192                 # output size; null: the video's frame size
width: 640
resize_policy: resize       # resize (each axis on its own) | crop (centred, keeps the aspect)
environment: own_camera     # the domain label (replay keeps one share per label)
scene_name: null            # null: the file's stem
first_frame: 0              # the frames used: first_frame..last_frame (inclusive), every stride-th
last_frame: null
stride: 1
