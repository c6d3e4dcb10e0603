"""`cslam view RUN`: a run folder (or a protocol's) in the browser, on viser.

`RunViewer` puts the GUI on a viser server: which run (a protocol folder's replicate, strategy
and stream) and which scene, a switch per layer, the map's colouring, a frame slider with play,
the frame's image and depth, and its frames.csv numbers. "reload" reads the folder again: a
running run's scenes appear as they finish (a scene's trajectory.txt is written at its end).
`save_recording` writes the scene as a file that opens without the run folder.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np

from continual_slam.viewer import drawing
from continual_slam.viewer.run_folder import find_runs, load_scene, scene_names
from continual_slam.viewer.scene_view import LAYERS, MAP_COLOURINGS, FrameView, SceneView

#: frames.csv columns shown beside the replay, in this order, where present
FRAME_NUMBERS = (
    "timestamp_s",
    "speed_mps",
    "driven_m",
    "step_translation_m",
    "gt_step_translation_m",
    "step_rotation_deg",
    "gt_step_rotation_deg",
    "median_depth_m",
    "abs_rel",
    "expert_loss_last_cycle",
    "generalizer_loss_last_cycle",
    "step_seconds",
)
PLAY_FRAMES_PER_SECOND = 10.0


class RunViewer:
    """The viewer of the runs at or under `root` on `server` (a viser.ViserServer)."""

    def __init__(self, server, root: Path, scene: str | None = None) -> None:
        self.server, self.root = server, Path(root)
        self.runs = find_runs(self.root)
        self.view: SceneView | None = None
        self._lock = threading.RLock()  # a slider set here calls its callback
        server.scene.set_up_direction("-y")
        gui = server.gui
        labels = list(self.runs)
        self.run_choice = gui.add_dropdown("run", labels, initial_value=labels[0])
        self.run_choice.visible = len(labels) > 1
        names = scene_names(self.runs[labels[0]])
        self.scene_choice = gui.add_dropdown(
            "scene", names or ["(none yet)"], initial_value=scene if scene in names else None
        )
        self.reload_button = gui.add_button(
            "reload", hint="read the folder again: a running run's scenes as they finish"
        )
        with gui.add_folder("layers"):
            self.layer_boxes = {
                label: gui.add_checkbox(label, label not in ("reference map", "rejected loops"))
                for label in LAYERS
            }
        self.colouring = gui.add_dropdown("map colour", MAP_COLOURINGS)
        self.slider = gui.add_slider("frame", 0, 1, 1, 0)
        self.play = gui.add_checkbox("play", False)
        self.image_panel = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="image")
        self.depth_panel = gui.add_image(np.zeros((8, 8, 3), np.uint8), label="depth")
        self.numbers = gui.add_markdown("")
        gui.add_markdown(drawing.LEGEND)
        self.run_choice.on_update(lambda _: self._pick_run())
        self.scene_choice.on_update(lambda _: self.show_scene())
        self.reload_button.on_click(lambda _: self.reload())
        for label, box in self.layer_boxes.items():
            box.on_update(lambda _, label=label, box=box: self._set_layer(label, box.value))
        self.colouring.on_update(lambda _: self._recolour())
        self.slider.on_update(lambda _: self._show_frame(int(self.slider.value)))
        self._stop = threading.Event()
        threading.Thread(target=self._play_loop, name="cslam-view-play", daemon=True).start()
        self.show_scene()

    def _pick_run(self) -> None:
        names = scene_names(self.runs[self.run_choice.value]) or ["(none yet)"]
        self.scene_choice.options = names
        self.scene_choice.value = names[0]
        self.show_scene()

    def reload(self) -> SceneView | None:
        """Read the folder again: its runs, the chosen run's scenes, the chosen scene."""
        with self._lock:
            self.runs = find_runs(self.root)
            self.run_choice.options = list(self.runs)
            names = scene_names(self.runs[self.run_choice.value]) or ["(none yet)"]
            current = self.scene_choice.value
            self.scene_choice.options = names
            self.scene_choice.value = current if current in names else names[0]
            return self.show_scene()

    def show_scene(self) -> SceneView | None:
        """Draw the chosen scene (read from its folder now), replacing the one shown."""
        folder = self.runs[self.run_choice.value] / "scenes" / str(self.scene_choice.value)
        with self._lock:
            if self.view is not None:
                self.view.remove()
                self.view = None
            if not (folder / "trajectory.txt").is_file():
                self.numbers.content = f"no trajectory in `{folder}` yet"
                return None
            self.view = SceneView(self.server.scene, load_scene(folder))
            self._look_at_scene(self.view)
            for label, box in self.layer_boxes.items():
                self.view.set_layer_visible(label, box.value)
            self.view.set_map_colouring(self.colouring.value)
            last = len(self.view.data.T_world_cam) - 1
            self.slider.max = max(last, 1)
            self.slider.value = last
            self._update_panels(self.view.show_frame(last))
            return self.view

    def _look_at_scene(self, view: SceneView) -> None:
        position, look_at = view.overview_camera()
        cameras = [self.server.initial_camera]
        cameras += [client.camera for client in self.server.get_clients().values()]
        for camera in cameras:
            camera.up = (0.0, -1.0, 0.0)
            camera.position = position
            camera.look_at = look_at

    def _set_layer(self, label: str, visible: bool) -> None:
        with self._lock:
            if self.view is not None:
                self.view.set_layer_visible(label, visible)

    def _recolour(self) -> None:
        with self._lock:
            if self.view is not None:
                self.view.set_map_colouring(self.colouring.value)

    def _show_frame(self, row: int) -> None:
        with self._lock:
            if self.view is not None:
                self._update_panels(self.view.show_frame(row))

    def _update_panels(self, frame: FrameView) -> None:
        for panel, picture in ((self.image_panel, frame.image), (self.depth_panel, frame.depth)):
            panel.visible = picture is not None  # a run without outputs.frames has none
            if picture is not None:
                panel.image = picture
        self.numbers.content = frame_markdown(frame)

    def _play_loop(self) -> None:
        while not self._stop.wait(1.0 / PLAY_FRAMES_PER_SECOND):
            if self.play.value and self.view is not None:
                last = len(self.view.data.T_world_cam) - 1
                self.slider.value = 0 if self.slider.value >= last else self.slider.value + 1

    def close(self) -> None:
        self._stop.set()


def frame_markdown(frame: FrameView) -> str:
    """The frame's index and its frames.csv numbers as a markdown table."""
    lines = [f"**frame {frame.frame_index}**", "", "| | |", "|---|---|"]
    for key in FRAME_NUMBERS:
        value = frame.row.get(key)
        if value is not None:
            lines.append(
                f"| {key} | {value:.4g} |" if isinstance(value, float) else f"| {key} | {value} |"
            )
    return "\n".join(lines)


def save_recording(server, view: SceneView, path: Path, seconds_per_frame: float = 0.1) -> Path:
    """The scene as a file that opens without the run folder: `.html` (one self-contained page,
    viser's embedded client) or `.viser` (viser's recording format, for viser's own player).
    The recording replays the scene frame by frame, then holds the whole path."""
    path = Path(path)
    if path.suffix not in (".html", ".viser"):
        raise ValueError(f"{path}: a recording is a .html or a .viser file")
    serializer = server.get_scene_serializer()
    for row in range(len(view.data.T_world_cam)):
        view.show_frame(row)
        serializer.insert_sleep(seconds_per_frame)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".html":
        path.write_text(serializer.as_html())
    else:
        path.write_bytes(serializer.serialize())
    return path
