"""Samples, datasets and their loaders; the errors a dataset raises for bad input."""

from continual_slam.data.files import CorruptImageError, DatasetFormatError
from continual_slam.data.types import Frame, Triplet, collate_triplets

__all__ = ["CorruptImageError", "DatasetFormatError", "Frame", "Triplet", "collate_triplets"]
