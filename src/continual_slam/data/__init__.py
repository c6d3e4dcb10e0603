"""Samples, datasets and their loaders."""

from continual_slam.data.types import Frame, Triplet, collate_triplets

__all__ = ["Frame", "Triplet", "collate_triplets"]
