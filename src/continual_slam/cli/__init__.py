"""Command-line entry points: `cslam` (list, ...) and the Hydra jobs behind train.py."""
