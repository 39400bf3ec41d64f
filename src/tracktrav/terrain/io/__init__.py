"""Terrain file formats. Every reader returns a `Terrain`; formats live only here."""

from __future__ import annotations

from pathlib import Path

from ...errors import InputError
from ..dem import Terrain
from .npz import read_npz, write_npz

__all__ = ["load_terrain", "save_terrain"]


def load_terrain(path) -> Terrain:
    """Load a DEM from ``path`` (`.npz`; other formats are dispatched by suffix)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"terrain file {path} does not exist")
    if path.is_dir():
        raise InputError(f"terrain path {path} is a folder; give a DEM file (.npz)")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return read_npz(path)
    raise InputError(f"terrain file {path}: unsupported format {suffix or '(none)'}; expected .npz")


def save_terrain(terrain: Terrain, path) -> None:
    """Write ``terrain`` to ``path`` by suffix (`.npz`)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        write_npz(terrain, path)
        return
    raise InputError(f"cannot write terrain to {path}: unsupported format {suffix or '(none)'}; expected .npz")
