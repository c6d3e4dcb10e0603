from __future__ import annotations

import pytest
import viser


@pytest.fixture
def server():
    """A viser server on a free port of localhost."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    yield server
    server.stop()
