"""Add-ons: continual-learning methods that attach to a learner of any strategy.

`strategy=dual +addon@strategy.addons.generalizer.ewc=ewc` gives CL-SLAM's generalizer an EWC
penalty; see `base.StrategyAddon` for the hooks and their order.
"""

from continual_slam.strategies.addons.agem import AGemAddon
from continual_slam.strategies.addons.base import StrategyAddon, trainable_parameters
from continual_slam.strategies.addons.der import DerAddon
from continual_slam.strategies.addons.distill import DistillAddon
from continual_slam.strategies.addons.ewc import EwcAddon, OnlineEwcAddon
from continual_slam.strategies.addons.mas import MasAddon
from continual_slam.strategies.addons.mir import MirAddon
from continual_slam.strategies.addons.si import SiAddon

__all__ = [
    "AGemAddon",
    "DerAddon",
    "DistillAddon",
    "EwcAddon",
    "MasAddon",
    "MirAddon",
    "OnlineEwcAddon",
    "SiAddon",
    "StrategyAddon",
    "trainable_parameters",
]
