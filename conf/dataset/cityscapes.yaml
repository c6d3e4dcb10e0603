# One Cityscapes snippet (leftImg8bit_sequence + vehicle_sequence + timestamp_sequence + camera),
# read in place. For pre-training on many snippets use dataset/cityscapes_sequences.
_target_: continual_slam.data.cityscapes.CityscapesSnippet
root: ???                   # the folder holding leftImg8bit_sequence/, vehicle_sequence/, ...
split: train                # train | val | test
city: aachen
sequence: "000000"          # SEQ of CITY_SEQ_FRAME
frame: null                 # any FRAME of the snippet (e.g. the annotated one); null: SEQ's only one
height: 192
width: 640
resize_policy: crop         # after the bonnet cut 2048x768 (8:3) -> 192x640 (10:3) without squashing
crop_bottom_fraction: 0.25  # cut the ego vehicle's bonnet (0: the authors' uncut frame)
boxes_dir: null             # optional dynamic-object boxes, CITY_SEQ_FRAME_leftImg8bit.txt
environment: cityscapes
