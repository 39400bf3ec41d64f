"""Terrain: the DEM, its generators, features and file formats."""

from .dem import Terrain
from .features import PatchFeatures, fit_plane, patch_features
from . import generators

__all__ = ["Terrain", "PatchFeatures", "fit_plane", "patch_features", "generators"]
