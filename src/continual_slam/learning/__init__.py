"""The learning layer: learners and the self-supervised forward pass over a triplet.

Below `continual_slam.strategies` and `continual_slam.lit`, above networks, losses and data.
"""

from continual_slam.learning.learner import Learner, OptimizerFactory, clone_networks
from continual_slam.learning.triplet_forward import (
    TripletFeatures,
    TripletPrediction,
    forward_triplet,
)

__all__ = [
    "Learner",
    "OptimizerFactory",
    "TripletFeatures",
    "TripletPrediction",
    "clone_networks",
    "forward_triplet",
]
