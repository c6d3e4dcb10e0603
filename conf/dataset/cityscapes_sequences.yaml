# Many Cityscapes snippets of one split, each its own scene: an entry of
# stream.pretraining_scenes that the pre-training stage expands into its snippets.
_target_: continual_slam.data.cityscapes.CityscapesSequences
root: ???                   # the folder holding leftImg8bit_sequence/, vehicle_sequence/, ...
split: train
cities: null                # a list of city names; null: every city of the split
max_snippets: null          # at most this many, spread evenly and deterministically; null: all
height: 192
width: 640
resize_policy: crop
crop_bottom_fraction: 0.25
boxes_dir: null
environment: cityscapes
