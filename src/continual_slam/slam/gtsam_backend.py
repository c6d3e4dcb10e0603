"""The pose-graph backend (paper sec. 4, Fig. 3): loop detection, verification, gtsam, map.

Per used frame: an odometry edge enters the graph, the frame's place descriptor is compared with
the scene's earlier ones, and a proposed loop gets its transform from the PoseNet, is verified
photometrically with the DepthNet's depth, and enters the graph as a robust edge, after which the
graph is optimised. Every ``keyframe_every``-th frame's depth goes into the dense map. Whenever
a frame's depth is computed (keyframes, candidates) its odometry step is warped too, and that
error feeds the scene's reference for the verifier's relative threshold. Given the scene's
ground truth at the end, the map is scored against the world's exact geometry.
"""

from __future__ import annotations

import json
import logging
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from continual_slam.atomic_io import atomic_write_bytes
from continual_slam.data.types import Frame
from continual_slam.evaluation.alignment import umeyama
from continual_slam.evaluation.loop_metrics import loop_detection_quality
from continual_slam.evaluation.map_metrics import map_quality, nearest_distances_m
from continual_slam.evaluation.trajectory_io import format_kitti_poses
from continual_slam.geometry import invert_transform
from continual_slam.registry import SLAM_BACKENDS
from continual_slam.slam.base import (
    SceneGroundTruth,
    SlamBackend,
    check_state,
    poses_from_state,
    poses_state,
)
from continual_slam.slam.dense_map import (
    DenseMap,
    GroundTruthView,
    plot_map_against_reference,
    plot_map_top_down,
    ply_bytes,
)
from continual_slam.slam.loop_detector import (
    Descriptor,
    LoopCandidate,
    LoopDetector,
    LoopNet,
    build_descriptor,
)
from continual_slam.slam.loop_verification import ACCEPTED, PhotometricVerifier, warp_error
from continual_slam.slam.pose_graph import PoseGraph
from continual_slam.slam.reference_error import OdometryErrorReference

log = logging.getLogger(__name__)


@torch.no_grad()
def loop_transform(pose_net: nn.Module, image_earlier: Tensor, image_later: Tensor) -> np.ndarray:
    """(4, 4) float64 T_earlier_later of a loop pair, images (1, 3, H, W) in [0, 1].

    The PoseNet takes the pair in temporal order and returns T_later_earlier (earlier-camera
    points into the later camera); the loop edge needs the later camera in the earlier frame, its
    inverse. (The authors' code inserts T_later_earlier itself, the inverted edge.)
    """
    T_later_earlier = pose_net(image_earlier, image_later).T_later_earlier[0]
    return invert_transform(T_later_earlier.double()).cpu().numpy()


@dataclass
class LoopRecord:
    """One loop candidate as loops.json lists it: scene frame indices and graph keys of both
    frames, similarity, verdict (``accepted`` or the rejection reason), the verification's
    numbers (reference_error: the scene's odometry-step error then; max_error: the threshold the
    photometric error was held against) and the loop transform T_earlier_later (None when not
    finite)."""

    frame_earlier: int
    frame_later: int
    key_earlier: int
    key_later: int
    similarity: float
    reason: str
    photometric_error: float | None
    overlap: float | None
    reference_error: float | None
    max_error: float | None
    T_earlier_later: list[list[float]] | None

    @property
    def accepted(self) -> bool:
        return self.reason == ACCEPTED


def _loop_record(record: dict) -> LoopRecord:
    """A LoopRecord from its asdict() form, which must hold exactly the record's fields."""
    names = {field.name for field in fields(LoopRecord)}
    if not isinstance(record, dict) or set(record) != names:
        got = sorted(record) if isinstance(record, dict) else type(record).__name__
        raise ValueError(f"a loop record in the state needs the fields {sorted(names)}, got {got}")
    return LoopRecord(**record)


def _device(module: nn.Module) -> torch.device:
    parameter = next(module.parameters(), None)
    return torch.device("cpu") if parameter is None else parameter.device


@contextmanager
def _inference(*modules: nn.Module) -> Iterator[None]:
    """No gradients and eval mode (batch norm must not update running statistics), restoring
    every submodule's mode afterwards: the networks belong to the learner."""
    modes = [(m, m.training) for module in modules for m in module.modules()]
    try:
        for module in modules:
            module.eval()
        with torch.no_grad():
            yield
    finally:
        for m, training in modes:
            m.training = training


@SLAM_BACKENDS.register("gtsam")
class GtsamBackend(SlamBackend):
    """Pose graph SLAM over one scene at a time.

    detector / verifier / dense_map: the parts (defaults when None); pose_graph: a factory of
    the scene's PoseGraph (Hydra ``_partial_``); loopnet_weights_path: torchvision
    mobilenet_v3_small ImageNet state dict for LoopNet, None to fall back to the depth encoder's
    pooled features (logged); descriptor: replaces both (any (B, 3, H, W) -> (B, D) callable);
    ply_binary: binary (compact) or ASCII map.ply.

    Holds every used frame's image as uint8 (3 H W bytes each) for loop transforms, and its
    intrinsics (for the map's ground-truth reference).
    """

    def __init__(
        self,
        detector: LoopDetector | None = None,
        verifier: PhotometricVerifier | None = None,
        pose_graph: Callable[[], PoseGraph] = PoseGraph,
        dense_map: DenseMap | None = None,
        loopnet_weights_path: str | Path | None = None,
        descriptor: Descriptor | None = None,
        ply_binary: bool = True,
    ) -> None:
        self.detector = detector if detector is not None else LoopDetector()
        self.verifier = verifier if verifier is not None else PhotometricVerifier()
        self.pose_graph_factory = pose_graph
        self.dense_map = dense_map if dense_map is not None else DenseMap()
        self.loopnet = None if loopnet_weights_path is None else LoopNet(loopnet_weights_path)
        self._fixed_descriptor = descriptor
        self.ply_binary = ply_binary
        self.reset()

    def reset(self) -> None:
        """Forget the scene, and its networks: set_networks() must follow."""
        self._depth_net: nn.Module | None = None
        self._pose_net: nn.Module | None = None
        self._descriptor: Descriptor | None = None
        self.graph = self.pose_graph_factory()
        self.detector.reset()
        self.dense_map.reset()
        self.reference = OdometryErrorReference(self.verifier.reference_window)
        self._indices: list[int] = []
        self._odometry: list[np.ndarray] = []
        self._images: list[Tensor] = []
        self._intrinsics: list[Tensor] = []  # (3, 3) float32 per used frame
        self.loops: list[LoopRecord] = []

    def set_networks(self, depth_net: nn.Module, pose_net: nn.Module) -> None:
        self._depth_net, self._pose_net = depth_net, pose_net
        if self._fixed_descriptor is not None:
            self._descriptor = self._fixed_descriptor
        else:
            if self.loopnet is not None:
                self.loopnet.to(_device(depth_net))
            self._descriptor = build_descriptor(self.loopnet, depth_net)

    def add_frame(self, frame: Frame, T_prev_cur: np.ndarray | None) -> None:
        if self._depth_net is None or self._pose_net is None or self._descriptor is None:
            raise RuntimeError(
                "the gtsam backend needs set_networks(depth_net, pose_net) after reset() and "
                "before the scene's first add_frame()"
            )
        if T_prev_cur is None:
            if len(self.graph):
                raise ValueError("only the first frame of a scene may come without odometry")
            self.graph.add_first()
            self._odometry.append(np.eye(4))
        else:
            if not len(self.graph):
                raise ValueError("the first frame of a scene defines the world frame: no odometry")
            T_prev_cur = np.asarray(T_prev_cur, np.float64)
            if T_prev_cur.shape != (4, 4) or not np.all(np.isfinite(T_prev_cur)):
                raise ValueError(f"frame {frame.index}: odometry must be a finite (4, 4) transform")
            self.graph.add_odometry(T_prev_cur)
            self._odometry.append(self._odometry[-1] @ T_prev_cur)
        key = len(self.graph) - 1
        self._indices.append(frame.index)
        self._images.append((frame.image.detach().cpu().clamp(0, 1) * 255).round().to(torch.uint8))
        self._intrinsics.append(frame.K.detach().cpu().float().clone())

        device = _device(self._depth_net)
        image = frame.image.detach()[None].float().to(device)
        with _inference(self._depth_net, self._pose_net):
            candidate = self.detector.add(self._descriptor(image)[0])
            keyframe = self.dense_map.is_keyframe(key)
            depth = self._depth_net(image).depth[0] if keyframe or candidate else None
            if keyframe:
                self.dense_map.add_keyframe(key, frame.image, depth, frame.K)
            if depth is not None and T_prev_cur is not None:
                self._add_reference(frame, image, depth, T_prev_cur)
            if candidate is not None:
                self._consider_loop(candidate, frame, image, depth)

    def _add_reference(
        self, frame: Frame, image: Tensor, depth: Tensor, T_prev_cur: np.ndarray
    ) -> None:
        """The odometry step's own warp error (previous used frame into this one)."""
        image_prev = self._images[-2].to(image.device).float() / 255.0
        valid_mask = None if frame.valid_mask is None else frame.valid_mask.to(image.device)
        error, _ = warp_error(
            image[0], image_prev, depth, frame.K.to(image.device), T_prev_cur, valid_mask
        )
        if error is not None:
            self.reference.add(error)

    def _consider_loop(
        self, candidate: LoopCandidate, frame: Frame, image: Tensor, depth: Tensor
    ) -> None:
        """Loop transform, verification and, when accepted, the edge and an optimisation."""
        j, i = candidate.key_earlier, candidate.key_later
        image_earlier = self._images[j].to(image.device).float()[None] / 255.0
        T_earlier_later = loop_transform(self._pose_net, image_earlier, image)
        valid_mask = None if frame.valid_mask is None else frame.valid_mask.to(image.device)
        reference_error = self.reference.value()
        check = self.verifier(
            image[0],
            image_earlier[0],
            depth,
            frame.K.to(image.device),
            T_earlier_later,
            valid_mask,
            reference_error=reference_error,
        )
        finite = bool(np.all(np.isfinite(T_earlier_later)))
        self.loops.append(
            LoopRecord(
                frame_earlier=self._indices[j],
                frame_later=self._indices[i],
                key_earlier=j,
                key_later=i,
                similarity=candidate.similarity,
                reason=check.reason,
                photometric_error=check.photometric_error,
                overlap=check.overlap,
                reference_error=reference_error,
                max_error=check.max_error,
                T_earlier_later=T_earlier_later.tolist() if finite else None,
            )
        )
        if not check.accepted:
            log.info(
                "loop candidate frames %d -> %d (similarity %.3f) rejected: %s",
                self._indices[j],
                self._indices[i],
                candidate.similarity,
                check.reason,
            )
            return
        self.graph.add_loop(j, i, T_earlier_later)
        self.graph.optimize()
        self.detector.accepted(candidate)
        log.info(
            "loop closed between frames %d and %d (similarity %.3f, photometric error %.3f <= "
            "%.3f)",
            self._indices[j],
            self._indices[i],
            candidate.similarity,
            check.photometric_error,
            check.max_error,
        )

    def state_dict(self) -> dict:
        """The scene so far: frame indices, chained odometry (N, 4, 4) float64, the kept images
        (3, H, W) uint8 and intrinsics (N, 3, 3) float32, the loop records (asdict) and the
        graph's, detector's, map's and odometry-error reference's states.
        The images make it about 3 H W bytes per used frame."""
        _, odometry = self.odometry_trajectory()
        intrinsics = torch.stack(self._intrinsics) if self._intrinsics else torch.zeros(0, 3, 3)
        return {
            "type": type(self).__name__,
            "indices": list(self._indices),
            "odometry": poses_state(odometry),
            "images": list(self._images),
            "intrinsics": intrinsics,
            "loops": [asdict(record) for record in self.loops],
            "graph": self.graph.state_dict(),
            "detector": self.detector.state_dict(),
            "dense_map": self.dense_map.state_dict(),
            "reference": self.reference.state_dict(),
        }

    def load_state_dict(self, state: dict) -> None:
        check_state(
            state,
            type(self).__name__,
            (
                "indices",
                "odometry",
                "images",
                "intrinsics",
                "loops",
                "graph",
                "detector",
                "dense_map",
                "reference",
            ),
        )
        graph = self.pose_graph_factory()
        graph.load_state_dict(state["graph"])
        self.detector.load_state_dict(state["detector"])
        self.dense_map.load_state_dict(state["dense_map"])
        self.reference.load_state_dict(state["reference"])
        odometry = poses_from_state(state["odometry"])
        lengths = {
            "indices": len(state["indices"]),
            "odometry": len(odometry),
            "images": len(state["images"]),
            "intrinsics": len(state["intrinsics"]),
            "graph": len(graph),
            "detector": len(self.detector),
        }
        if len(set(lengths.values())) > 1:
            raise ValueError(f"gtsam backend state: frames per part differ: {lengths}")
        self.graph = graph
        self._indices = [int(index) for index in state["indices"]]
        self._odometry = odometry
        self._images = list(state["images"])
        self._intrinsics = [
            torch.as_tensor(K, dtype=torch.float32).clone() for K in state["intrinsics"]
        ]
        self.loops = [_loop_record(record) for record in state["loops"]]

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self._indices, np.int64), self.graph.poses()

    def odometry_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        poses = np.stack(self._odometry) if self._odometry else np.zeros((0, 4, 4))
        return np.asarray(self._indices, np.int64), poses

    def latest_pose(self) -> np.ndarray | None:
        return self.graph.latest_pose()

    def loops_accepted(self) -> int:
        return self.graph.num_loops

    def summary(self) -> dict:
        rejected = Counter(record.reason for record in self.loops if not record.accepted)
        accepted = sum(record.accepted for record in self.loops)
        return {
            "loops_accepted": accepted,
            "loops_rejected": sum(rejected.values()),
            "loops_rejected_by_reason": dict(sorted(rejected.items())),
        }

    def write_outputs(
        self, folder: Path, ground_truth: SceneGroundTruth | None = None, figures: bool = True
    ) -> dict:
        """loops.json, trajectory_odometry.txt, map.ply and map.png; returns summary() and
        map_points.

        With ground-truth poses and depth, also map_reference.ply (the keyframes' true depth
        along their true poses, voxelised like the map), map.png comparing map and reference,
        and the map's scores against it (:func:`map_quality`'s keys): ``map_*`` as built,
        ``map_aligned_*`` after the rigid (Umeyama) fit of the trajectory to the ground truth,
        ``map_odometry_*`` along the odometry without loop closure (what the loops bought).
        With ground-truth poses, the loops' precision and recall against the true revisits
        (`continual_slam.evaluation.loop_metrics`).
        Only keyframes with ground-truth depth are scored; ``map_keyframes_scored`` says how
        many, ``map_points`` stays the count of map.ply.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        _, T_world_cam = self.trajectory()
        _, T_world_cam_odometry = self.odometry_trajectory()
        weights = iter(self.graph.loop_weights())
        loops = [
            {**asdict(r), "weight": float(next(weights)) if r.accepted else None}
            for r in self.loops
        ]
        summary = self.summary()
        report = {
            **summary,
            "similarity_threshold": self.detector.similarity_threshold,
            "loops": loops,
        }
        atomic_write_bytes(folder / "loops.json", (json.dumps(report, indent=2) + "\n").encode())
        atomic_write_bytes(
            folder / "trajectory_odometry.txt", format_kitti_poses(T_world_cam_odometry).encode()
        )
        points, colours = self.dense_map.world_points(T_world_cam)
        atomic_write_bytes(folder / "map.ply", ply_bytes(points, colours, self.ply_binary))
        metrics = {**summary, "map_points": len(points)}
        if ground_truth is not None and ground_truth.T_world_cam is not None:
            metrics.update(self._loop_quality(ground_truth.T_world_cam))
        views = self._ground_truth_views(ground_truth)
        if views is None:
            if figures:
                plot_map_top_down(folder / "map.png", points, colours, T_world_cam, folder.name)
            return metrics
        scored = self._score_map(folder, views, ground_truth.T_world_cam, figures)
        return {**metrics, **scored, "map_points": len(points)}

    def _loop_quality(self, gt_T_world_cam: np.ndarray) -> dict:
        """The loops against the ground truth's revisits (`loop_detection_quality`)."""
        pairs = [(r.key_earlier, r.key_later, r.accepted) for r in self.loops]
        gt = np.asarray(gt_T_world_cam, np.float64)[self._indices]
        return loop_detection_quality(pairs, gt, self.detector.exclude_recent)

    def _ground_truth_views(
        self, ground_truth: SceneGroundTruth | None
    ) -> dict[int, GroundTruthView] | None:
        """The map's keyframes as ground truth has them, posed relative to the scene's first
        used frame (the estimate's world); None (logged) when there is nothing to score with."""
        if ground_truth is None or ground_truth.T_world_cam is None or ground_truth.depth_m is None:
            return None
        keys = self.dense_map.keys
        gt = np.asarray(ground_truth.T_world_cam, np.float64)
        if not keys:
            log.info("no map metrics: the map has no keyframes")
            return None
        if gt.ndim != 3 or gt.shape[1:] != (4, 4) or len(gt) <= max(self._indices):
            raise ValueError(
                f"ground-truth poses {gt.shape} must be (N, 4, 4) over the scene's frames, "
                f"up to frame {max(self._indices)}"
            )
        T_first_world = np.linalg.inv(gt[self._indices[0]])
        views = {}
        for key in keys:
            index = self._indices[key]
            depth = ground_truth.depth_m(index)
            if depth is None:
                continue
            image = self._images[key].float() / 255.0
            if tuple(depth.shape) != (1, *image.shape[1:]):
                raise ValueError(
                    f"ground-truth depth of frame {index} is {tuple(depth.shape)}, expected "
                    f"(1, {image.shape[1]}, {image.shape[2]}) (the frame's image size)"
                )
            views[key] = GroundTruthView(
                image, depth, self._intrinsics[key], T_first_world @ gt[index]
            )
        if not views:
            log.info("no map metrics: none of the %d keyframes has ground-truth depth", len(keys))
            return None
        if len(views) < len(keys):
            log.info(
                "map metrics over %d of %d keyframes (the others have no ground-truth depth)",
                len(views),
                len(keys),
            )
        return views

    def _score_map(
        self,
        folder: Path,
        views: dict[int, GroundTruthView],
        gt_T_world_cam: np.ndarray,
        figures: bool,
    ) -> dict:
        """map_reference.ply, map.png against the reference (with figures), and the map_*
        metrics."""
        indices, T_world_cam = self.trajectory()
        _, T_world_cam_odometry = self.odometry_trajectory()
        gt = np.asarray(gt_T_world_cam, np.float64)
        gt = np.linalg.inv(gt[indices[0]]) @ gt[indices]
        keys = sorted(views)
        reference, reference_colours = self.dense_map.reference_points(views)
        atomic_write_bytes(
            folder / "map_reference.ply", ply_bytes(reference, reference_colours, self.ply_binary)
        )
        points, _ = self.dense_map.world_points(T_world_cam, keys)
        metrics = {"map_keyframes_scored": len(keys)}
        quality = map_quality(points, reference)
        metrics.update({f"map_{name}": value for name, value in quality.items()})
        try:
            R, t, _ = umeyama(T_world_cam[:, :3, 3], gt[:, :3, 3], with_scale=False)
            aligned = map_quality(points @ R.T + t, reference)
        except ValueError as error:  # a straight drive leaves the roll about it undetermined
            log.info("no aligned map metrics: %s", error)
            aligned = dict.fromkeys(quality)
        metrics.update({f"map_aligned_{name}": value for name, value in aligned.items()})
        odometry_points, _ = self.dense_map.world_points(T_world_cam_odometry, keys)
        odometry = map_quality(odometry_points, reference)
        metrics.update({f"map_odometry_{name}": value for name, value in odometry.items()})
        if not figures:
            return metrics
        plot_map_against_reference(
            folder / "map.png",
            points,
            nearest_distances_m(points, reference),
            T_world_cam,
            reference,
            reference_colours,
            gt,
            folder.name,
        )
        return metrics
