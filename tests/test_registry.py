import pytest

from continual_slam.registry import Registry, UnknownNameError


def test_register_get_and_list():
    registry = Registry("widgets")

    @registry.register("round")
    class Round:
        """A round widget."""

    assert registry.get("round") is Round
    assert registry.names() == ["round"]
    assert "round" in registry
    assert registry.target_of("round").endswith("Round")


def test_unknown_name_suggests_and_lists_valid_names():
    registry = Registry("widgets")
    registry.register("reservoir")(type("Reservoir", (), {}))
    registry.register("fifo")(type("Fifo", (), {}))
    with pytest.raises(UnknownNameError, match="Did you mean 'reservoir'") as error:
        registry.get("resevoir")
    assert "Valid names: fifo, reservoir" in str(error.value)


def test_two_classes_cannot_share_a_name():
    registry = Registry("widgets")
    registry.register("a")(type("A", (), {}))
    with pytest.raises(ValueError, match="already registered"):
        registry.register("a")(type("B", (), {}))
