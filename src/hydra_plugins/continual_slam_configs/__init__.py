"""Registers continual_slam's structured config schemas when Hydra scans its plugins.

Hydra imports every module under the `hydra_plugins` namespace before it composes a config (as
it does for its own launchers' schemas), so `adaptation: base` in conf/train.yaml resolves in
`python train.py`, in the compose API and in a user's own Hydra app alike.
"""

from continual_slam.deploy.config_schema import register_configs

register_configs()
