"""A deployment's depth against the scenes' ground truth: per used frame as the online learner
predicts it (`scene_depth_scorer`), and after each scene on held-out frames of every
environment (`DepthForgetting`: the accuracy matrix of `continual_slam.evaluation.depth_forgetting`,
in summary.json and depth_forgetting.png).

A scene has ground-truth depth when it says so (`has_depth`) and gives `depth_m(index)`
(1, H, W) metres at its image size (the synthetic world's exact depth, KITTI's annotated depth);
frames without it are not scored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from continual_slam.adaptation.scene import DepthScorer
from continual_slam.evaluation.depth_forgetting import (
    backward_transfer,
    forward_transfer,
    plot_depth_forgetting,
)
from continual_slam.evaluation.depth_metrics import DepthScore, score_depth, summarise_depth_scores
from continual_slam.strategies import ContinualStrategy

#: the errors of the accuracy matrix (summarise_depth_scores' keys without "depth_"), each with
#: its BWT and FWT; a1 is the accuracy (delta < 1.25) in GEM's sense
FORGETTING_ERRORS = ("abs_rel", "a1", "median_scaled_abs_rel", "median_scaled_a1")


@dataclass(frozen=True)
class DepthEvaluation:
    """min_depth_m / max_depth_m: the ground truth's valid range (80 m as on KITTI);
    heldout_frames: frames taken, evenly spaced, from each held-out scene."""

    min_depth_m: float = 1e-3
    max_depth_m: float = 80.0
    heldout_frames: int = 8

    def score(self, pred_m: Tensor, gt_m: Tensor) -> DepthScore | None:
        return score_depth(pred_m, gt_m, self.min_depth_m, self.max_depth_m)


def scene_depth_scorer(scene, settings: DepthEvaluation) -> DepthScorer | None:
    """Scores a predicted (H, W) depth of the scene's frame index, or None for a scene without
    ground-truth depth."""
    if not getattr(scene, "has_depth", False):
        return None

    def score(index: int, pred_m: Tensor) -> DepthScore | None:
        gt_m = scene.depth_m(index)
        return None if gt_m is None else settings.score(pred_m, gt_m)

    return score


@dataclass
class HeldOutFrames:
    """One environment's held-out frames: images (F, 3, H, W) in [0, 1] and their ground-truth
    depths (F, 1, H, W) metres."""

    environment: str
    images: Tensor
    depths_m: Tensor


def load_heldout_frames(scenes: Sequence, count: int) -> list[HeldOutFrames]:
    """`count` evenly spaced frames with ground-truth depth of each scene, one scene per
    environment (ValueError for a scene without depth or a second scene of an environment)."""
    heldout: dict[str, HeldOutFrames] = {}
    for scene in scenes:
        environment = str(scene.environment)
        if environment in heldout:
            raise ValueError(f"two held-out scenes of environment {environment!r}")
        if not getattr(scene, "has_depth", False):
            raise ValueError(
                f"held-out scene {scene.scene_name} of {environment!r} has no ground-truth depth"
            )
        indices = np.unique(np.linspace(0, len(scene) - 1, min(count, len(scene))).round())
        frames = [(scene[int(i)].image, scene.depth_m(int(i))) for i in indices]
        frames = [(image, depth) for image, depth in frames if depth is not None]
        heldout[environment] = HeldOutFrames(
            environment,
            torch.stack([image for image, _ in frames]),
            torch.stack([depth for _, depth in frames]),
        )
    return list(heldout.values())


@torch.no_grad()
def score_heldout(
    depth_net: nn.Module, heldout: Sequence[HeldOutFrames], settings: DepthEvaluation
) -> dict[str, dict]:
    """{environment: summarise_depth_scores of its frames} for one DepthNet, run in eval mode
    (every submodule's mode restored afterwards: the network belongs to a learner)."""
    modes = [(module, module.training) for module in depth_net.modules()]
    device = next(depth_net.parameters()).device
    depth_net.eval()
    try:
        results = {}
        for frames in heldout:
            predicted = depth_net(frames.images.to(device)).depth.cpu()
            scores = [
                settings.score(p[0], g[0]) for p, g in zip(predicted, frames.depths_m, strict=True)
            ]
            results[frames.environment] = summarise_depth_scores([s for s in scores if s])
        return results
    finally:
        for module, training in modes:
            module.training = training


class DepthForgetting:
    """The accuracy matrix of a stream, row by row: `add_row` after the start and after each
    scene scores every learner of the strategy on every held-out environment. `rows` is
    summary.json's `depth_forgetting.rows` and comes back from it on resume."""

    def __init__(
        self,
        heldout: Sequence[HeldOutFrames],
        settings: DepthEvaluation,
        rows: list[dict] | None = None,
    ) -> None:
        self.heldout = list(heldout)
        self.settings = settings
        self.rows: list[dict] = list(rows or [])

    @property
    def environments(self) -> list[str]:
        return [frames.environment for frames in self.heldout]

    def add_row(self, after: str, trained: Sequence[str], strategy: ContinualStrategy) -> None:
        """Score the strategy's learners now; `after`: "start" or the scene's folder name,
        `trained`: the environments trained on in it."""
        scores = {
            name: score_heldout(learner.depth_net, self.heldout, self.settings)
            for name, learner in strategy.learners.items()
        }
        self.rows.append({"after": after, "trained": list(trained), "scores": scores})

    def report(self) -> dict:
        """summary.json's `depth_forgetting`: the rows, and per learner and error of
        FORGETTING_ERRORS the matrix (None where unscored) with its BWT and FWT."""
        environments = self.environments
        trained = [row["trained"] for row in self.rows]
        learners = list(self.rows[0]["scores"]) if self.rows else []
        matrices: dict[str, dict] = {}
        for learner in learners:
            matrices[learner] = {}
            for error in FORGETTING_ERRORS:
                matrix = self.matrix(learner, error)
                matrices[learner][error] = {
                    "matrix": [[_plain(v) for v in row] for row in matrix],
                    "bwt": backward_transfer(matrix, environments, trained),
                    "fwt": forward_transfer(matrix, environments, trained),
                }
        return {
            "environments": environments,
            "min_depth_m": self.settings.min_depth_m,
            "max_depth_m": self.settings.max_depth_m,
            "heldout_frames": {f.environment: len(f.images) for f in self.heldout},
            "rows": self.rows,
            "learners": matrices,
        }

    def matrix(self, learner: str, error: str) -> np.ndarray:
        """(rows, environments) of one learner's error, NaN where unscored."""
        return np.array(
            [
                [
                    _nan(row["scores"][learner].get(environment, {}).get(f"depth_{error}"))
                    for environment in self.environments
                ]
                for row in self.rows
            ],
            np.float64,
        ).reshape(len(self.rows), len(self.environments))

    def plot(self, path: Path, error: str = "abs_rel") -> None:
        learners = list(self.rows[0]["scores"]) if self.rows else []
        plot_depth_forgetting(
            path,
            {learner: self.matrix(learner, error) for learner in learners},
            [row["after"] for row in self.rows],
            self.environments,
            error,
        )


def _nan(value: float | None) -> float:
    return np.nan if value is None else float(value)


def _plain(value: float) -> float | None:
    return None if not np.isfinite(value) else float(value)
