"""Named registries of pluggable components (strategies, buffers, datasets, SLAM backends).

A registry is for discovery, listing and validation. Objects are always built by Hydra from the
`_target_` of `conf/<group>/<name>.yaml`; the registry only knows which names exist and which
class each name stands for, so configs can be checked before any work starts.

Third-party packages add entries through the entry-point group `continual_slam.<kind>`, each entry
pointing at the registered class (``name = "package.module:Class"``).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable
from importlib import import_module
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from continual_slam.errors import UserError


class UnknownNameError(UserError, KeyError):
    """A name that is not registered; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError quotes its message otherwise
        return str(self.args[0])


class PluginLoadError(UserError, ImportError):
    """An installed package's entry point that does not load (e.g. its source was removed)."""


class Registry:
    """Maps short names to classes for one kind of component."""

    def __init__(self, kind: str, builtin_modules: tuple[str, ...] = ()) -> None:
        self.kind = kind
        self.entry_point_group = f"continual_slam.{kind}"
        self._builtin_modules = builtin_modules
        self._entries: dict[str, type] = {}
        self._discovered = False

    def register(self, name: str) -> Callable[[type], type]:
        """Class decorator: ``@STRATEGIES.register("dual")``."""

        def decorator(cls: type) -> type:
            existing = self._entries.get(name)
            if existing is not None and existing is not cls:
                raise ValueError(
                    f"{self.kind} name {name!r} is already registered by "
                    f"{existing.__module__}.{existing.__qualname__}"
                )
            self._entries[name] = cls
            return cls

        return decorator

    def _discover(self) -> None:
        """Import the built-in modules and load every entry point; marked done only once all
        loaded, so a broken plugin fails every lookup instead of leaving a partial registry."""
        if self._discovered:
            return
        for module in self._builtin_modules:
            import_module(module)
        for entry in entry_points(group=self.entry_point_group):
            self._entries.setdefault(entry.name, self._load(entry))
        self._discovered = True

    def _load(self, entry: EntryPoint) -> type:
        try:
            return entry.load()
        except Exception as error:
            dist = getattr(entry, "dist", None)
            package = f"the installed package {dist.name} {dist.version}" if dist else "a package"
            uninstall = f"`pip uninstall {dist.name}`" if dist else "uninstalling it"
            raise PluginLoadError(
                f"{package} registers the {self.kind} entry point {entry.name!r} = "
                f"{entry.value!r} (group {self.entry_point_group}), which does not load: "
                f"{type(error).__name__}: {error}. Reinstall that package, or remove it with "
                f"{uninstall}."
            ) from error

    def names(self) -> list[str]:
        """All registered names, sorted."""
        self._discover()
        return sorted(self._entries)

    def get(self, name: str) -> type:
        """The class registered under ``name``; unknown names list the valid ones."""
        self._discover()
        try:
            return self._entries[name]
        except KeyError:
            close = difflib.get_close_matches(name, self._entries, n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise UnknownNameError(
                f"unknown {self.kind} {name!r}.{hint} Valid names: {', '.join(self.names())}"
            ) from None

    def target_of(self, name: str) -> str:
        """Import path of the registered class, as a Hydra ``_target_`` would spell it."""
        cls = self.get(name)
        return f"{cls.__module__}.{cls.__qualname__}"

    def items(self) -> list[tuple[str, type]]:
        return [(name, self._entries[name]) for name in self.names()]

    def __contains__(self, name: Any) -> bool:
        self._discover()
        return name in self._entries


DATASETS = Registry(
    "datasets",
    (
        "continual_slam.data.toy",
        "continual_slam.data.kitti_odometry",
        "continual_slam.data.folder",
        "continual_slam.data.video",
        "continual_slam.data.cityscapes",
        "continual_slam.data.robotcar",
        "continual_slam.synthetic.dataset",
    ),
)
STRATEGIES = Registry("strategies", ("continual_slam.strategies",))
ADDONS = Registry("addons", ("continual_slam.strategies.addons",))
BUFFERS = Registry("buffers", ("continual_slam.buffers",))
SLAM_BACKENDS = Registry("slam_backends", ("continual_slam.slam",))

REGISTRIES: dict[str, Registry] = {
    "datasets": DATASETS,
    "strategies": STRATEGIES,
    "addons": ADDONS,
    "buffers": BUFFERS,
    "slam": SLAM_BACKENDS,
}
