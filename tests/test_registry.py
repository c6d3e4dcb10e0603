from importlib.metadata import EntryPoint

import pytest

import continual_slam.registry as registry_module
from continual_slam.registry import PluginLoadError, Registry, UnknownNameError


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


def test_a_plugin_that_does_not_load_fails_every_lookup_by_name(monkeypatch):
    """A package whose source was removed but whose entry point is still installed: each lookup
    names the entry point, not just the first one (later ones must not see a partial registry)."""
    group = "continual_slam.widgets"
    broken = EntryPoint("gone", "no_such_plugin_module.widget:Gone", group)
    monkeypatch.setattr(registry_module, "entry_points", lambda group: [broken])
    registry = Registry("widgets")
    registry.register("round")(type("Round", (), {}))
    for _ in range(2):
        with pytest.raises(PluginLoadError, match="'gone' = 'no_such_plugin_module.widget:Gone'"):
            registry.get("round")
