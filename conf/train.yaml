# Continual deployment: python train.py [group=option ...]
defaults:
  - dataset: synthetic
  - stream: paper
  - model: monodepth2
  - loss: self_supervised
  - strategy: dual
  - buffer: unbounded
  - slam: gtsam              # loop closure, pose graph, dense map (odometry: chaining alone)
  - trainer: cpu
  - logger: wandb
  - adaptation: base         # typed: continual_slam.adaptation.options.AdaptationOptions
  - _self_
  - experiment: null        # last: an experiment overrides this file's values too

task: adapt
seed: 0
init_state: null            # start from another run's state/ folder instead of model.weights
resume: auto                # a run folder with saved state continues only with the settings it
                            # was made with (state/fingerprint.json; others are refused, naming
                            # the keys); force: continue it with these settings all the same
checks: {}                  # pipeline checks: {metrics.json key: minimum}; the run fails unless
                            # some scene reaches each (experiment=smoke_slam: a loop, a map)

# adaptation: the online updates' options, a typed schema with one default each: the fields
# of continual_slam.adaptation.options.AdaptationOptions (each explained in its docstring), composed
# from `adaptation: base` above; `python train.py --cfg job --package adaptation` prints them.
# Set any of them here or on the command line: adaptation.update_cycles=3 (c in the paper),
# adaptation.min_distance_m, adaptation.fast_path, adaptation.automask (off; the authors: on),
# adaptation.checkpoint_every_frames, adaptation.asynchronous.enabled=true, adaptation.optimizer.lr,
# adaptation.adaptive_cycles.enabled=true (stop a frame's cycles once the loss stopped improving).

outputs:
  video: false              # per scene overlay.mp4: input, depth and the path so far, one video
                            # frame per used frame (its frames are files until the scene ends,
                            # so a killed run keeps them; continual_slam.evaluation.overlay)
  figures: true             # per scene trajectory.png, diagnostics.png and map.png, per run
                            # summary.png and depth_forgetting.png;
                            # false leaves them out (long sweeps), not the files they show
  keep_state: true          # false: remove state/ (the networks, optimisers and replay buffer,
                            # the largest part of a run folder) once the run has finished; an
                            # interrupted run keeps it and resumes; a finished one cannot go on

evaluation:
  depth:                    # the depth against the scenes' ground truth (where they have it):
                            # per used frame (metrics.json depth_*, frames.csv abs_rel) and on
                            # stream.heldout_scenes after each scene (depth forgetting)
    min_depth_m: 0.001      # ground-truth pixels outside [min, max] are not scored; the
    max_depth_m: 80.0       # prediction is clamped to it (80 m as on KITTI, Monodepth2)
    heldout_frames: 8       # frames per held-out scene, evenly spaced

pretraining:                # the stream's first stage, on stream.pretraining_scenes
  run: auto                 # auto: only when model.weights is unset; always; never
  seed: ${seed}             # the pre-training's own seed: replicates of a deployment that vary
                            # seed alone share one pre-training (and its cache) by fixing it
  steps: 800                # optimiser steps (batches) of self-supervised pre-training (the
                            # protocol takes 1000; 200 were too few for the metric scale)
  batch_size: 4
  min_distance_m: ${adaptation.min_distance_m}  # keyframe triplets, as deployment sees them
  automask_warmup_steps: 200  # the first steps train without the auto-mask: from random weights
                            # it hides almost every pixel (the identity beats any random warp)
                            # and the networks escape to infinite depth with a constant pose
                            # (with it from the first step a pre-training learnt a backward pose)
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
    _target_: torch.optim.Adam  # fast but settled on sideways motion, which online adaptation
    _partial_: true             # did not undo; at 1e-4 it starts at millimetre steps and the
    lr: 1.0e-4                  # online loop learns scale and direction in the first scene.)
    betas: [0.9, 0.999]
    foreach: null           # torch's choice: the per-tensor loop on CPU (faster there), the
                            # foreach kernels on CUDA; the same arithmetic bit for bit
  lr_scheduler: null        # e.g. CosineAnnealingLR (_partial_, T_max: ${pretraining.steps}),
                            # stepped per batch
  seed_buffer: true         # the pre-training triplets seed the replay buffer (paper: Cityscapes)
  buffer_samples: null      # at most this many of them, evenly spread (null: all)
  cache: true               # reuse weights pre-trained with the same settings (any strategy)
  cache_dir: null           # null: $XDG_CACHE_HOME/continual_slam/pretrained

hydra:
  callbacks:
    run_folder_lock:          # one process per run folder (continual_slam.run_lock)
      _target_: continual_slam.cli.hydra_callbacks.RunFolderLock
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
