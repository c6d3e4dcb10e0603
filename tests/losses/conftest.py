"""Reuses the analytic plane scene of tests/geometry/conftest.py (loaded by path, since the test
folders are not packages)."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "_geometry_scene", Path(__file__).parents[1] / "geometry" / "conftest.py"
)
_scene = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_scene)

intrinsics = _scene.intrinsics
plane_scene = _scene.plane_scene
rigid_transform = _scene.rigid_transform
