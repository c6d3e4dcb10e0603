"""Learning without forgetting for continual_slam, as a third-party strategy plugin.

`LwfStrategy` is imported on first use: Hydra imports this package to read its config groups
(pkg://continual_slam_lwf.conf) in every `python train.py` call, `--help` and `--cfg job`
included, and the strategy's module imports torch (about 4 s here).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from continual_slam_lwf.strategy import LwfStrategy

__all__ = ["LwfStrategy"]


def __getattr__(name: str):
    if name == "LwfStrategy":
        from continual_slam_lwf.strategy import LwfStrategy

        return LwfStrategy
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
