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
  - pretraining: base        # typed: continual_slam.deploy.pretraining_options.PretrainingOptions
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
  frames: true              # per scene frames/: each used frame's input and depth as small
                            # JPEGs, shown by `cslam view <run folder>` beside the 3D scene
  figures: true             # per scene trajectory.png, diagnostics.png and map.png, per run
                            # summary.png and depth_forgetting.png;
                            # false leaves them out (long sweeps), not the files they show
  keep_state: true          # false: remove state/ (the networks, optimisers and replay buffer,
                            # the largest part of a run folder) once the run has finished; an
                            # interrupted run keeps it and resumes; a finished one cannot go on

viewer:                     # the live viewer in the browser (docs/viewer.md): the path, the
  enabled: false            # keyframes, the map and the loops shown as frames arrive; never
  host: 127.0.0.1           # stops the run (a port in use takes the next free one, a failure
  port: 8080                # warns once); afterwards: cslam view <run folder>

evaluation:
  depth:                    # the depth against the scenes' ground truth (where they have it):
                            # per used frame (metrics.json depth_*, frames.csv abs_rel) and on
                            # stream.heldout_scenes after each scene (depth forgetting)
    min_depth_m: 0.001      # ground-truth pixels outside [min, max] are not scored; the
    max_depth_m: 80.0       # prediction is clamped to it (80 m as on KITTI, Monodepth2)
    heldout_frames: 8       # frames per held-out scene, evenly spaced

# pretraining: the stream's first stage, on stream.pretraining_scenes: a typed schema with one
# default each, the fields of continual_slam.deploy.pretraining_options.PretrainingOptions
# (each explained in its docstring), composed from `pretraining: base` above; `python train.py
# --cfg job --package pretraining` prints them. E.g. pretraining.steps=600, pretraining.run=never.

hydra:
  callbacks:
    run_folder_lock:          # one process per run folder (continual_slam.run_lock)
      _target_: continual_slam.cli.hydra_callbacks.RunFolderLock
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
