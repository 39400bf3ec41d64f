"""Mesh scenes: several mesh files placed (and tiled) in one frame, described by a YAML file.

```yaml
# arena.yaml: paths are relative to this file; x, y, z in metres, yaw in degrees
meshes:
  - mesh: nist/stepfield.dae
    at: [0, 0, 0]
    tile: [3, 3]          # optional: repeat the tile nx x ny times (centred on `at`)
  - mesh: nist/full_ramp.dae
    at: [2.09, 0, 0]
    yaw_deg: 90
```
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...errors import InputError
from ..clouds import DemLayers
from ..meshes import dem_from_mesh, place_meshes, tile_mesh
from .meshes import load_mesh

SCENE_SUFFIXES = (".yaml", ".yml")


def load_scene(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a scene YAML and compose its meshes into (vertices (V, 3), faces (F, 3)).

    Raises
    ------
    InputError
        If the file is not a mapping with a non-empty ``meshes`` list, an entry lacks ``mesh`` or
        has a malformed ``at``/``yaw_deg``/``tile``/``pitch``, or a mesh file cannot be read.
    """
    from ..._yaml import load_yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(f"scene file {path} does not exist")
    doc = load_yaml(path.read_bytes(), f"scene file {path}")  # no aliases, bounded depth
    if not isinstance(doc, dict) or not isinstance(doc.get("meshes"), list) or not doc["meshes"]:
        raise InputError(f"scene file {path} must hold a non-empty list 'meshes' of entries "
                         "{mesh: FILE, at: [x, y, z], yaw_deg: A, tile: [nx, ny]}")
    items = []
    for k, entry in enumerate(doc["meshes"]):
        where = f"scene file {path}, meshes[{k}]"
        if not isinstance(entry, dict) or "mesh" not in entry:
            raise InputError(f"{where} must be a mapping with a 'mesh' file")
        unknown = set(entry) - {"mesh", "at", "yaw_deg", "tile", "pitch"}
        if unknown:
            raise InputError(f"{where} has unknown key(s) {', '.join(sorted(unknown))}; expected mesh, at, yaw_deg, "
                             "tile, pitch")
        try:
            at = [float(v) for v in entry.get("at", [0, 0, 0])]
            yaw = math.radians(float(entry.get("yaw_deg", 0.0)))
            nx, ny = (int(v) for v in entry.get("tile", [1, 1]))
        except (TypeError, ValueError):
            raise InputError(f"{where}: 'at' must be [x, y] or [x, y, z] numbers, 'yaw_deg' a number, "
                             "'tile' [nx, ny] integers") from None
        if len(at) == 2:
            at.append(0.0)
        if len(at) != 3:
            raise InputError(f"{where}: 'at' must be [x, y] or [x, y, z], got {entry.get('at')!r}")
        mesh_path = Path(entry["mesh"])
        if not mesh_path.is_absolute():
            mesh_path = path.parent / mesh_path
        v, f = load_mesh(mesh_path)
        if (nx, ny) != (1, 1):
            v, f = tile_mesh(v, f, nx, ny, entry.get("pitch"))
        items.append((v, f, (*at, yaw)))
    return place_meshes(items)


def dem_from_scene_file(path, resolution: float, *, bounds=None) -> DemLayers:
    """Compose a scene YAML (see the module docstring) and rasterise its top surface."""
    vertices, faces = load_scene(path)
    try:
        return dem_from_mesh(vertices, faces, resolution, bounds=bounds)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
