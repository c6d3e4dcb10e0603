# Continual deployment: python train.py [group=option ...]
defaults:
  - dataset: synthetic
  - stream: paper
  - model: monodepth2
  - loss: self_supervised
  - strategy: dual
  - buffer: unbounded
  - slam: odometry
  - trainer: cpu
  - logger: wandb
  - _self_
  - experiment: null        # last: an experiment overrides this file's values too

task: adapt
seed: 0
init_state: null            # start from another run's state/ folder instead of model.weights

adaptation:
  update_cycles: 5          # c in the paper
  min_distance_m: 0.2       # skip frames until the robot drove this far
  freeze_encoders: true
  fast_path: true           # exact reuse of frozen-encoder features; false: the naive step
  split_replay: false       # fast path: replay batches take the online sample from the cache and
                            # encode only the replayed ones (exact up to rounding)
  channels_last: false      # fast path: networks in channels-last memory (the same arithmetic,
                            # summed in another order); docs/performance.md measures both
  loss_scales: null         # approximation, e.g. [0]: the online loss on these scales only (null:
                            # all loss.num_scales, as the paper); docs/performance.md measures it
  automask: false           # the online loss's auto-mask (null: loss.automask; the authors: on).
                            # Off: with it, a wrong pose (a turn carried past the corner or into
                            # the next scene) makes the warped error exceed the identity's, so
                            # the pixels that would correct it are masked and the error persists
                            # (docs/fidelity.md: the main job's ATE over three seeds either way).
                            # Pre-training keeps loss.automask.
  num_workers: 0            # DataLoader workers decoding frames ahead of the online loop
  checkpoint_every_frames: 0  # in-scene checkpoint after every N incoming frames (0: only after
                            # each scene); a killed run resumes there, ending bit-identical on CPU
  max_speed_mps: 70.0       # speed readings above it (or negative, NaN) are replaced by the last
                            # valid one and counted (continual_slam.lit.input_guard)
  max_consecutive_faults: 10  # updates in a row with a non-finite loss or gradient (each one is
                            # skipped and counted) before the scene stops with an error
  mmap_threshold_bytes: null  # e.g. 1048576: glibc mmaps every tensor of 1 MiB and more, so freed
                            # ones leave the resident set at once, but steps get slower (allocator.py)
  release_heap_after_scene: true  # give free heap pages back (malloc_trim) after each scene
  asynchronous:             # CoVIO-style: poses at once from the current weights, updates in a
    enabled: false          # worker thread behind the camera (continual_slam.lit.asynchronous)
    max_lag_frames: 10      # a pose waits for the updates when its weights are older than this
    realtime: true          # feed frames at their timestamps' pace, as a live camera does
  optimizer:
    _target_: torch.optim.Adam
    _partial_: true
    lr: 1.0e-4
    betas: [0.9, 0.999]

pretraining:                # the stream's first stage, on stream.pretraining_scenes
  run: auto                 # auto: only when model.weights is unset; always; never
  steps: 800                # optimiser steps (batches) of self-supervised pre-training (the
                            # protocol takes 1000; 200 were too few for the metric scale: the
                            # first scene's path came out 0.23 long; with 600 the first scene's
                            # ATE was 10.8-10.9 % of the path, with 800 9.1 %, one run each)
  batch_size: 4
  min_distance_m: ${adaptation.min_distance_m}  # keyframe triplets, as deployment sees them
  automask_warmup_steps: 200  # the first steps train without the auto-mask: from random weights
                            # it hides almost every pixel (the identity beats any random warp)
                            # and the networks escape to infinite depth with a constant pose
                            # (measured at 48x160: 1000 steps with it throughout learnt a
                            # backward pose, cos -0.78 to the truth; with 300 steps of warm-up
                            # cos 0.9996, median depth 17 m)
  augmentation:             # the authors' (Monodepth2's), per sample; null: none
    _target_: continual_slam.data.augmentation.TripletAugmentation
    flip_probability: 0.5   # mirror the whole triplet
    colour_jitter_probability: 0.5  # jitter what the networks see (the loss: the originals)
    brightness: 0.2
    contrast: 0.2
    saturation: 0.2
    hue: 0.1
  log_images_every_n_steps: 100
  optimizer:                # the paper's rate. (At 1e-3 the PoseNet learns the metric scale
    _target_: torch.optim.Adam  # in ~50 steps but settled on sideways motion, which online
    _partial_: true             # adaptation did not undo; at 1e-4 it starts at millimetre steps
    lr: 1.0e-4                  # and the online loop learns scale and direction in scene 1.)
    betas: [0.9, 0.999]
  lr_scheduler: null        # e.g. CosineAnnealingLR (_partial_, T_max: ${pretraining.steps}),
                            # stepped per batch
  seed_buffer: true         # the pre-training triplets seed the replay buffer (paper: Cityscapes)
  buffer_samples: null      # at most this many of them, evenly spread (null: all)
  cache: true               # reuse weights pre-trained with the same settings (any strategy)
  cache_dir: null           # null: $XDG_CACHE_HOME/continual_slam/pretrained

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
