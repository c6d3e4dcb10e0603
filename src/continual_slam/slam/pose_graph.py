"""The pose graph of one scene (gtsam): a Pose3 per used frame, odometry and loop edges.

Node k is the k-th used frame of the scene and its value is ``T_world_cam`` (camera to world, the
world frame being the first camera's). An edge between nodes a and b measures ``T_a_b`` (node b's
camera in node a's frame), which is what ``gtsam.BetweenFactorPose3(a, b, T_a_b)`` expects:
its error is ``log(T_a_b^-1 X_a^-1 X_b)``. Odometry edges are (k-1, k) with ``T_prev_cur``; a
loop edge goes from the earlier frame j to the later frame i with ``T_j_i`` (the authors' code
inserts the inverse, which pulls the loop the wrong way; tests pin the direction).

Sigmas are 6-vectors in gtsam's Pose3 tangent order: rotation about the camera's x, y, z axes in
radians, then translation along x (right), y (down), z (forward) in metres.

gtsam's objects do not serialise, so the graph's state is the sequence of operations it was given
(nodes, edges, optimisations); loading replays them, which leaves iSAM2 as it was.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import gtsam
import numpy as np
import torch

from continual_slam.slam.base import check_settings, check_state

log = logging.getLogger(__name__)

OPTIMIZERS = ("isam2", "lm")
ROBUST_KERNELS = ("huber", "cauchy", "none")


def _sigmas(name: str, values: Sequence[float]) -> np.ndarray:
    sigmas = np.asarray(list(values), np.float64)
    if sigmas.shape != (6,) or not np.all(np.isfinite(sigmas)) or not np.all(sigmas > 0):
        raise ValueError(f"{name} must be 6 positive numbers (rx ry rz in rad, tx ty tz in m)")
    return sigmas


def _pose3(T: np.ndarray) -> gtsam.Pose3:
    T = np.asarray(T, np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise ValueError(f"a pose must be a finite (4, 4) transform, got {T.tolist()}")
    return gtsam.Pose3(T)


class PoseGraph:
    """Odometry chain plus loop edges, optimised on demand.

    odometry_sigmas / loop_sigmas / prior_sigmas: noise of one odometry step, one loop edge and
    the prior that fixes node 0 at its pose. Loop edges are robust: robust_kernel "huber" or
    "cauchy" with robust_threshold in whitened units, or "none" (Gaussian). gtsam applies the
    kernel to the Mahalanobis norm of the whole 6-d error, so the default 3.5 (about the 95 %
    quantile of that norm for a Gaussian edge, sqrt(chi2_6(0.95)) = 3.55) keeps a loop that agrees
    with its sigmas at full weight; Huber's scalar 1.345 would under-correct genuine loops.
    optimizer: "isam2" (incremental, relinearising isam2_updates times per optimisation) or "lm"
    (Levenberg-Marquardt on the whole graph, at most lm_max_iterations).

    Between optimisations a new node's estimate is the previous node's estimate composed with the
    odometry, which is the optimum as long as no loop edge was added since.
    """

    def __init__(
        self,
        odometry_sigmas: Sequence[float] = (0.01, 0.01, 0.01, 0.1, 0.1, 0.1),
        loop_sigmas: Sequence[float] = (0.02, 0.02, 0.02, 0.2, 0.2, 0.2),
        prior_sigmas: Sequence[float] = (1e-6,) * 6,
        robust_kernel: str = "huber",
        robust_threshold: float = 3.5,
        optimizer: str = "isam2",
        isam2_updates: int = 3,
        lm_max_iterations: int = 100,
    ) -> None:
        if optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {optimizer!r}")
        if robust_kernel not in ROBUST_KERNELS:
            raise ValueError(
                f"robust_kernel must be one of {', '.join(ROBUST_KERNELS)}, got {robust_kernel!r}"
            )
        if not robust_threshold > 0:
            raise ValueError(f"robust_threshold must be positive, got {robust_threshold}")
        if isam2_updates < 1 or lm_max_iterations < 1:
            raise ValueError("isam2_updates and lm_max_iterations must be at least 1")
        sigmas = {
            name: _sigmas(name, values)
            for name, values in [
                ("odometry_sigmas", odometry_sigmas),
                ("loop_sigmas", loop_sigmas),
                ("prior_sigmas", prior_sigmas),
            ]
        }
        diagonal = gtsam.noiseModel.Diagonal.Sigmas
        self._odometry_noise = diagonal(sigmas["odometry_sigmas"])
        self._prior_noise = diagonal(sigmas["prior_sigmas"])
        loop_noise = diagonal(sigmas["loop_sigmas"])
        if robust_kernel == "none":
            self._loop_noise = loop_noise
        else:
            kernel = getattr(gtsam.noiseModel.mEstimator, robust_kernel.capitalize())
            self._loop_noise = gtsam.noiseModel.Robust.Create(
                kernel.Create(robust_threshold), loop_noise
            )
        self.optimizer = optimizer
        self.isam2_updates = isam2_updates
        self.lm_max_iterations = lm_max_iterations
        self._settings = {
            **{name: values.tolist() for name, values in sigmas.items()},
            "robust_kernel": robust_kernel,
            "robust_threshold": float(robust_threshold),
            "optimizer": optimizer,
            "isam2_updates": int(isam2_updates),
            "lm_max_iterations": int(lm_max_iterations),
        }
        self._clear()

    def _clear(self) -> None:
        self._poses: list[np.ndarray] = []
        self._loops: list[gtsam.BetweenFactorPose3] = []
        # LM: every factor so far; iSAM2: the factors and new values not yet given to it.
        self._graph = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        self._isam: gtsam.ISAM2 | None = None
        # (name, *arguments) of every add_* and optimize() so far, arrays as given (float64).
        self._operations: list[tuple] = []

    def __len__(self) -> int:
        return len(self._poses)

    def _add(self, factor, key: int | None = None, T_world_cam: np.ndarray | None = None) -> None:
        self._graph.add(factor)
        if key is not None:
            if self.optimizer == "isam2":
                self._new_values.insert(key, _pose3(T_world_cam))
            self._poses.append(np.asarray(T_world_cam, np.float64))

    def add_first(self, T_world_cam: np.ndarray | None = None) -> int:
        """Node 0 with a prior at T_world_cam (4, 4) (the identity by default); returns 0."""
        if self._poses:
            raise ValueError("the graph already has its first node")
        T = np.eye(4) if T_world_cam is None else np.array(T_world_cam, np.float64)
        self._add(gtsam.PriorFactorPose3(0, _pose3(T), self._prior_noise), 0, T)
        self._operations.append(("first", T))
        return 0

    def add_odometry(self, T_prev_cur: np.ndarray) -> int:
        """A new node after the last one, T_prev_cur (4, 4) its camera in the previous one's
        frame; returns the new node's key."""
        if not self._poses:
            raise ValueError("add the first node before odometry")
        T_prev_cur = np.array(T_prev_cur, np.float64)
        key = len(self._poses)
        factor = gtsam.BetweenFactorPose3(key - 1, key, _pose3(T_prev_cur), self._odometry_noise)
        self._add(factor, key, self._poses[-1] @ T_prev_cur)
        self._operations.append(("odometry", T_prev_cur))
        return key

    def add_loop(self, key_earlier: int, key_later: int, T_earlier_later: np.ndarray) -> None:
        """A robust loop edge: T_earlier_later (4, 4) is the later frame's camera in the earlier
        frame's camera. Call optimize() afterwards."""
        if not 0 <= key_earlier < key_later < len(self._poses):
            raise ValueError(
                f"a loop edge needs 0 <= earlier < later < {len(self._poses)}, got "
                f"({key_earlier}, {key_later})"
            )
        T_earlier_later = np.array(T_earlier_later, np.float64)
        factor = gtsam.BetweenFactorPose3(
            key_earlier, key_later, _pose3(T_earlier_later), self._loop_noise
        )
        self._add(factor)
        self._loops.append(factor)
        self._operations.append(("loop", int(key_earlier), int(key_later), T_earlier_later))

    @property
    def num_loops(self) -> int:
        return len(self._loops)

    def loop_weights(self) -> np.ndarray:
        """(L,) weight in [0, 1] the robust kernel gives each loop edge at the current estimate,
        in insertion order (1 for a Gaussian edge or one within the threshold)."""
        weights = []
        for factor in self._loops:
            values = gtsam.Values()
            for key in factor.keys():
                values.insert(key, gtsam.Pose3(self._poses[key]))
            noise = factor.noiseModel()
            if isinstance(noise, gtsam.noiseModel.Robust):
                distance = noise.noise().mahalanobisDistance(factor.unwhitenedError(values))
                weights.append(float(noise.robust().weight(distance)))
            else:
                weights.append(1.0)
        return np.asarray(weights, np.float64)

    def optimize(self) -> None:
        """Re-estimate every node from all edges so far."""
        if not self._poses:
            return
        self._operations.append(("optimize",))
        if self.optimizer == "isam2":
            result = self._optimize_isam2()
        else:
            initial = gtsam.Values()
            for key, T in enumerate(self._poses):
                initial.insert(key, gtsam.Pose3(T))
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(self.lm_max_iterations)
            result = gtsam.LevenbergMarquardtOptimizer(self._graph, initial, params).optimize()
        self._poses = [result.atPose3(key).matrix() for key in range(len(self._poses))]

    def _optimize_isam2(self) -> gtsam.Values:
        if self._isam is None:
            params = gtsam.ISAM2Params()
            params.setRelinearizeThreshold(0.01)  # rad / m: relinearise what a loop moved
            params.relinearizeSkip = 1
            self._isam = gtsam.ISAM2(params)
        self._isam.update(self._graph, self._new_values)
        self._graph = gtsam.NonlinearFactorGraph()
        self._new_values = gtsam.Values()
        for _ in range(self.isam2_updates - 1):  # relinearise around the new estimate
            self._isam.update()
        return self._isam.calculateEstimate()

    def poses(self) -> np.ndarray:
        """(N, 4, 4) current T_world_cam estimates of the nodes, key order."""
        if not self._poses:
            return np.zeros((0, 4, 4))
        return np.stack(self._poses)

    def latest_pose(self) -> np.ndarray | None:
        """(4, 4) current T_world_cam estimate of the last node, None in an empty graph."""
        return self._poses[-1] if self._poses else None

    def state_dict(self) -> dict:
        """The settings, the operations so far ((name, *arguments), transforms as (4, 4) float64
        tensors) and the estimate (N, 4, 4) float64 they led to."""
        return {
            "type": type(self).__name__,
            "settings": dict(self._settings),
            "operations": [
                tuple(torch.from_numpy(a) if isinstance(a, np.ndarray) else a for a in operation)
                for operation in self._operations
            ],
            "poses": torch.from_numpy(self.poses()),
        }

    def load_state_dict(self, state: dict) -> None:
        """Replace the graph by a replay of the saved operations. An estimate that differs from
        the saved one (another gtsam build) is logged: the graph is then valid, not identical."""
        check_state(state, type(self).__name__, ("settings", "operations", "poses"))
        check_settings(type(self).__name__, state["settings"], self._settings)
        self._clear()
        for operation in state["operations"]:
            self._replay(operation)
        if not np.array_equal(self.poses(), np.asarray(state["poses"], np.float64)):
            log.warning("the replayed pose graph differs from the saved estimate")

    def _replay(self, operation: tuple) -> None:
        methods = {
            "first": self.add_first,
            "odometry": self.add_odometry,
            "loop": self.add_loop,
            "optimize": self.optimize,
        }
        name, *arguments = operation
        if name not in methods:
            raise ValueError(f"pose graph state: unknown operation {name!r}")
        methods[name](*(a.numpy() if isinstance(a, torch.Tensor) else a for a in arguments))
