from __future__ import annotations

import pytest
from tests.slam.support import render_loop_scene


@pytest.fixture(scope="session")
def loop_scene(tmp_path_factory):
    """The short two-lap synthetic scene (rendered once per test session, about 2 s)."""
    return render_loop_scene(tmp_path_factory.mktemp("slam_loop_scene"))
