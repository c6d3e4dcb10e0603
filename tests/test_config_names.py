"""Unknown option names are refused by Hydra with the list of valid ones."""

import pytest
from hydra.errors import MissingConfigException
from tests.testing.configs import compose_config


@pytest.mark.parametrize(
    "group, known",
    [("strategy", "dual"), ("buffer", "reservoir"), ("dataset", "kitti"), ("slam", "gtsam")],
)
def test_an_unknown_option_lists_the_valid_ones(group, known):
    with pytest.raises(MissingConfigException) as caught:
        compose_config("train", [f"{group}=no_such_option"])
    message = str(caught.value)
    assert f"Could not find '{group}/no_such_option'" in message
    assert f"Available options in '{group}'" in message and known in message
