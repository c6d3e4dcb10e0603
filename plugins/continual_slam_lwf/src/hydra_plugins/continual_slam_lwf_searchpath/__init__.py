"""Puts the plugin's config groups on Hydra's search path, so `strategy=lwf` composes."""

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class ContinualSlamLwfSearchPathPlugin(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        # Appended: the application's own conf/ keeps precedence over the plugin's files.
        search_path.append(provider="continual_slam_lwf", path="pkg://continual_slam_lwf.conf")
