"""One scene folder drawn on a viser scene: paths, keyframe frustums, the map and its
reference, loop links, and a replay camera that a frame slider moves (`SceneView.show_frame`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from continual_slam.evaluation.frame_images import read_rgb
from continual_slam.viewer import drawing
from continual_slam.viewer.run_folder import SceneData

#: at most this many keyframe frustums (every k-th used frame, k the smallest that keeps under)
MAX_KEYFRAMES = 40

#: the layers a user can switch on and off, by label: their node names
LAYERS = {
    "estimate": (drawing.NODE_ESTIMATE,),
    "odometry only": (drawing.NODE_ODOMETRY,),
    "ground truth": (drawing.NODE_TRUTH,),
    "keyframes": (drawing.NODE_KEYFRAMES,),
    "map": (drawing.NODE_MAP,),
    "reference map": (drawing.NODE_REFERENCE,),
    "accepted loops": (drawing.NODE_LOOPS_ACCEPTED,),
    "rejected loops": (drawing.NODE_LOOPS_REJECTED,),
}
MAP_COLOURINGS = ("image colours", "error to reference")


@dataclass(frozen=True)
class FrameView:
    """What the replay shows at one used frame: its index, image and depth picture (uint8 RGB,
    None where not recorded) and its frames.csv row."""

    frame_index: int
    image: np.ndarray | None
    depth: np.ndarray | None
    row: dict


class SceneView:
    """Draws `data` on `scene` (a viser SceneApi) and keeps the handles of its nodes."""

    def __init__(self, scene, data: SceneData) -> None:
        self.scene, self.data = scene, data
        self.size = drawing.view_scale(data.T_world_cam)
        self.width = self.size * 0.08
        self.handles: dict[str, object] = {}
        self.keyframe_rows = keyframe_rows(len(data.T_world_cam), MAX_KEYFRAMES)
        self.map_colouring = MAP_COLOURINGS[0]
        self._draw()

    def _draw(self) -> None:
        d, draw = self.data, self._keep
        draw(
            drawing.NODE_ESTIMATE,
            drawing.draw_path(
                self.scene,
                drawing.NODE_ESTIMATE,
                d.T_world_cam,
                drawing.COLOUR_ESTIMATE,
                self.width,
            ),
        )
        for name, poses, colour in (
            (drawing.NODE_ODOMETRY, d.T_world_cam_odometry, drawing.COLOUR_ODOMETRY),
            (drawing.NODE_TRUTH, d.T_world_cam_truth, drawing.COLOUR_TRUTH),
        ):
            if poses is not None:
                draw(name, drawing.draw_path(self.scene, name, poses, colour, self.width * 0.7))
        for row in self.keyframe_rows:
            index = int(d.frame_indices[row])
            name = f"{drawing.NODE_KEYFRAMES}/{index:06d}"
            image = read_rgb(d.images[index]) if index in d.images else None
            draw(name, drawing.draw_frustum(self.scene, name, d.T_world_cam[row], self.size, image))
        self._draw_map()
        if d.reference_points is not None:
            draw(
                drawing.NODE_REFERENCE,
                drawing.draw_points(
                    self.scene,
                    drawing.NODE_REFERENCE,
                    d.reference_points,
                    d.reference_colours,
                    self.size * 0.15,
                    visible=False,
                ),
            )
        for accepted, name, colour in (
            (True, drawing.NODE_LOOPS_ACCEPTED, drawing.COLOUR_ACCEPTED),
            (False, drawing.NODE_LOOPS_REJECTED, drawing.COLOUR_REJECTED),
        ):
            starts, ends = self.loop_ends(accepted)
            draw(
                name,
                drawing.draw_links(
                    self.scene, name, starts, ends, colour, self.width, visible=accepted
                ),
            )
        self.show_frame(len(d.T_world_cam) - 1)

    def _draw_map(self) -> None:
        d = self.data
        if d.map_points is None:
            return
        colours = d.map_colours
        if self.map_colouring == MAP_COLOURINGS[1] and d.map_error_m is not None:
            colours = drawing.error_colours(d.map_error_m)
        visible = getattr(self.handles.get(drawing.NODE_MAP), "visible", True)
        self._keep(
            drawing.NODE_MAP,
            drawing.draw_points(
                self.scene, drawing.NODE_MAP, d.map_points, colours, self.size * 0.15, visible
            ),
        )

    def _keep(self, name: str, handle) -> None:
        if handle is not None:
            self.handles[name] = handle

    def loop_ends(self, accepted: bool) -> tuple[np.ndarray, np.ndarray]:
        """(L, 3) and (L, 3): the estimated positions that the accepted (or the rejected) loop
        candidates join; candidates naming a frame outside the trajectory are left out."""
        starts, ends = [], []
        for loop in self.data.loops:
            rows = self.data.pose_index(loop.frame_earlier), self.data.pose_index(loop.frame_later)
            if loop.accepted == accepted and None not in rows:
                starts.append(self.data.T_world_cam[rows[0]][:3, 3])
                ends.append(self.data.T_world_cam[rows[1]][:3, 3])
        return np.reshape(starts, (-1, 3)), np.reshape(ends, (-1, 3))

    def overview_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """A viewpoint (position, look-at point) that shows every path from above and behind
        the start (-y is up)."""
        paths = [self.data.T_world_cam, self.data.T_world_cam_odometry, self.data.T_world_cam_truth]
        positions = np.concatenate([p[:, :3, 3] for p in paths if p is not None])
        low, high = positions.min(axis=0), positions.max(axis=0)
        centre, extent = (low + high) / 2, max(float((high - low).max()), 1.0)
        return centre + np.array([0.0, -0.7, -0.45]) * extent, centre

    def set_layer_visible(self, label: str, visible: bool) -> None:
        for prefix in LAYERS[label]:
            for name, handle in self.handles.items():
                if name == prefix or name.startswith(prefix + "/"):
                    handle.visible = visible

    def set_map_colouring(self, colouring: str) -> None:
        if colouring not in MAP_COLOURINGS:
            raise ValueError(f"map colouring must be one of {MAP_COLOURINGS}, not {colouring!r}")
        self.map_colouring = colouring
        self._draw_map()

    def show_frame(self, row: int) -> FrameView:
        """Move the replay to the used frame at trajectory row `row`: the camera there and the
        path up to it; returns what the side panel shows."""
        d = self.data
        row = int(np.clip(row, 0, len(d.T_world_cam) - 1))
        index = int(d.frame_indices[row])
        image = read_rgb(d.images[index]) if index in d.images else None
        self._keep(
            drawing.NODE_CAMERA,
            drawing.draw_frustum(
                self.scene,
                drawing.NODE_CAMERA,
                d.T_world_cam[row],
                self.size * 1.3,
                image,
                colour=drawing.COLOUR_CAMERA,
            ),
        )
        self._keep(
            drawing.NODE_PATH_SO_FAR,
            drawing.draw_path(
                self.scene,
                drawing.NODE_PATH_SO_FAR,
                d.T_world_cam[: row + 1],
                drawing.COLOUR_PATH_SO_FAR,
                self.width * 1.5,
            ),
        )
        depth = read_rgb(d.depths[index]) if index in d.depths else None
        return FrameView(index, image, depth, d.frames.get(index, {}))

    def remove(self) -> None:
        """Take every node of this scene off the viser scene."""
        for name in list(self.handles):
            self.scene.remove_by_name(name)
        self.handles.clear()


def keyframe_rows(count: int, limit: int) -> list[int]:
    """Every k-th of `count` rows from the first, k the smallest that gives at most `limit`."""
    if count <= 0:
        return []
    step = max(1, -(-count // limit))
    return list(range(0, count, step))
