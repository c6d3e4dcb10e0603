"""The live viewer (`python train.py viewer.enabled=true`, `cslam live ... --viewer`): the
scene drawn in the browser as its frames arrive.

The step only copies what it must (the pose, the input as uint8, a new depth map, a new
keyframe's cloud, new loop candidates: O(1) per frame; the whole path only when a loop closes
and moves it) into the viewer's state and returns; a drawing thread sends the newest state to
the browser, at most `max_draws_per_second`. Nothing the viewer does stops the run: a server
that cannot start, a port in use, a failing send each give one warning, and the run goes on.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
from dataclasses import dataclass, field

import numpy as np
import viser

from continual_slam.adaptation.scene import FrameObserver, FrameOutcome, SceneAdaptation
from continual_slam.evaluation.frame_diagnostics import FrameRecord
from continual_slam.evaluation.overlay import depth_panel
from continual_slam.viewer import drawing
from continual_slam.viewer.app import FRAME_NUMBERS

log = logging.getLogger(__name__)

#: a frustum at every this many used frames
KEYFRAME_EVERY = 10


@dataclass
class _LiveScene:
    """What the step handed over for one scene; the drawing thread reads it under the lock."""

    name: str
    T_world_cam: list[np.ndarray] = field(default_factory=list)
    frame_indices: list[int] = field(default_factory=list)
    images: dict[int, np.ndarray] = field(default_factory=dict)  # keyframe row -> uint8 RGB
    clouds: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # map key
    loops: list[tuple[int, int, bool]] = field(default_factory=list)  # rows, accepted
    latest_image: np.ndarray | None = None
    latest_depth: tuple[int, np.ndarray] | None = None
    latest_record: FrameRecord | None = None
    moved: bool = False  # a loop moved the path: everything is drawn again
    drawn_keys: set[int] = field(default_factory=set)
    drawn_keyframes: set[int] = field(default_factory=set)


class LiveViewer:
    """A viser server on `host`:`port` showing the scenes of a run as they run. `observer()`
    gives each scene's frame observer (continual_slam.adaptation.scene.FrameObserver)."""

    def __init__(
        self, host: str = "127.0.0.1", port: int = 8080, max_draws_per_second: float = 10.0
    ) -> None:
        self.server = None
        self.failed = False
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._closed = threading.Event()
        self._scene: _LiveScene | None = None
        self._interval_s = 1.0 / max_draws_per_second
        try:
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        except Exception as error:  # whatever stops the server must not stop the run
            self._fail(f"could not start on {host}:{port} ({error})")
            return
        bound = self.server.get_port()
        if port and bound != port:  # port 0: any free port, as the operating system picks
            log.warning("port %d is in use: the live viewer is on http://%s:%d", port, host, bound)
        else:
            log.info("live viewer on http://%s:%d", host, bound)
        self.url = f"http://{host}:{bound}"
        self.server.scene.set_up_direction("-y")
        gui = self.server.gui
        self._title = gui.add_markdown("waiting for the first frame")
        self._image_panel = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="image")
        self._depth_panel = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="depth")
        self._numbers = gui.add_markdown("")
        gui.add_markdown(drawing.LEGEND)
        self._thread = threading.Thread(target=self._draw_loop, name="cslam-viewer", daemon=True)
        self._thread.start()

    def observer(self, scene_name: str) -> FrameObserver:
        """The frame observer of a new scene (the previous scene's drawing is cleared)."""
        with self._lock:
            self._scene = _LiveScene(scene_name)
        self._wake.set()
        return self._observe

    def _observe(self, adaptation: SceneAdaptation, outcome: FrameOutcome) -> None:
        if self.failed or self.server is None or not outcome.used:
            return
        try:
            self._record(adaptation, outcome)
        except Exception as error:
            self._fail(f"could not take frame {outcome.frame_index} ({error!r})")
        self._wake.set()

    def _record(self, adaptation: SceneAdaptation, outcome: FrameOutcome) -> None:
        image = adaptation.window[-1].image.detach()
        image = (image.clamp(0, 1) * 255).round().byte().permute(1, 2, 0).cpu().numpy()
        slam = adaptation.slam
        dense_map = getattr(slam, "dense_map", None)
        loops = getattr(slam, "loops", [])
        with self._lock:
            scene = self._scene
            if scene is None:
                return
            row = len(scene.T_world_cam)
            if outcome.loop_closed:  # the optimised path moved: take it whole
                scene.T_world_cam = list(slam.trajectory()[1])
                scene.moved = True
            else:
                scene.T_world_cam.append(np.array(outcome.T_world_cam, np.float64))
            scene.frame_indices.append(outcome.frame_index)
            if row % KEYFRAME_EVERY == 0:
                scene.images[row] = image
            cloud = dense_map.cloud(row) if dense_map is not None else None
            if cloud is not None:
                scene.clouds[row] = cloud
            for loop in loops[len(scene.loops) :]:
                scene.loops.append((loop.key_earlier, loop.key_later, loop.accepted))
            scene.latest_image = image
            if outcome.depth is not None:
                index, depth = outcome.depth
                if scene.latest_depth is None or scene.latest_depth[0] != index:
                    scene.latest_depth = (index, depth.detach().cpu().numpy().copy())
            scene.latest_record = outcome.record  # made into numbers by the drawing thread

    def _draw_loop(self) -> None:
        drawn_scene = None
        while not self._closed.is_set():
            self._wake.wait()
            self._wake.clear()
            if self._closed.is_set() or self.failed:
                return
            try:
                drawn_scene = self._draw(drawn_scene)
            except Exception as error:
                self._fail(f"could not draw ({error!r})")
                return
            self._closed.wait(self._interval_s)

    def _draw(self, drawn_scene: _LiveScene | None) -> _LiveScene | None:
        with self._lock:
            scene = self._scene
            if scene is None:
                return drawn_scene
            T_world_cam = np.array(scene.T_world_cam)
            moved, scene.moved = scene.moved, False
            frame_indices = list(scene.frame_indices)
            new_keyframes = {
                r: scene.images[r] for r in scene.images if moved or r not in scene.drawn_keyframes
            }
            new_clouds = {
                k: c for k, c in scene.clouds.items() if moved or k not in scene.drawn_keys
            }
            loops = list(scene.loops)
            image, depth, record = scene.latest_image, scene.latest_depth, scene.latest_record
        row = {} if record is None else dataclasses.asdict(record)
        s = self.server.scene
        if scene is not drawn_scene:
            s.reset()
            s.set_up_direction("-y")
        if len(T_world_cam) == 0:
            return scene
        size = drawing.view_scale(T_world_cam)
        width = size * 0.08
        drawing.draw_path(s, drawing.NODE_ESTIMATE, T_world_cam, drawing.COLOUR_ESTIMATE, width)
        for r, picture in new_keyframes.items():
            if r < len(T_world_cam):
                name = f"{drawing.NODE_KEYFRAMES}/{frame_indices[r]:06d}"
                drawing.draw_frustum(s, name, T_world_cam[r], size, picture)
                scene.drawn_keyframes.add(r)
        for key, (points_cam, colours) in new_clouds.items():
            if key < len(T_world_cam):
                T = T_world_cam[key]
                points = points_cam @ T[:3, :3].T + T[:3, 3]
                drawing.draw_points(
                    s, f"{drawing.NODE_MAP}/{key:06d}", points, colours, size * 0.15, True
                )
                scene.drawn_keys.add(key)
        for accepted, name, colour in (
            (True, drawing.NODE_LOOPS_ACCEPTED, drawing.COLOUR_ACCEPTED),
            (False, drawing.NODE_LOOPS_REJECTED, drawing.COLOUR_REJECTED),
        ):
            pairs = [
                (a, b) for a, b, ok in loops if ok == accepted and max(a, b) < len(T_world_cam)
            ]
            starts = T_world_cam[[a for a, _ in pairs], :3, 3] if pairs else np.zeros((0, 3))
            ends = T_world_cam[[b for _, b in pairs], :3, 3] if pairs else np.zeros((0, 3))
            drawing.draw_links(s, name, starts, ends, colour, width, visible=True)
        drawing.draw_frustum(
            s, drawing.NODE_CAMERA, T_world_cam[-1], size * 1.3, image, colour=drawing.COLOUR_CAMERA
        )
        self._title.content = f"**{scene.name}**: {len(T_world_cam)} used frames"
        if image is not None:
            self._image_panel.image = image
        if depth is not None:
            self._depth_panel.image = depth_panel(depth[1], depth[1].shape)[:, :, ::-1]
        self._numbers.content = "\n".join(
            f"- {key}: {row[key]:.4g}" for key in FRAME_NUMBERS if isinstance(row.get(key), float)
        )
        return scene

    def _fail(self, what: str) -> None:
        if not self.failed:
            log.warning("the live viewer %s; the run goes on without it", what)
        self.failed = True

    def close(self) -> None:
        """Stop drawing and the server."""
        self._closed.set()
        self._wake.set()
        if self.server is not None:
            try:
                self.server.stop()
            except Exception as error:  # a server that broke has warned already
                log.debug("the live viewer's server did not stop cleanly: %r", error)
