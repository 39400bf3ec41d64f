"""The table of terrain file formats: by suffix, what a file holds, its reader and writer, and the
optional extra whose packages they need (one table, as trimesh keeps its loaders by extension).

Four kinds of file: ``dem`` (a height grid), ``cloud`` (points), ``mesh`` (triangles) and ``scene``
(a YAML of placed meshes). Two suffixes have two kinds and are told apart by content
(`terrain.io.importer.source_kind`): `.npz` (a DEM, or a structured array ``cloud``) and `.ply`
(a point cloud, or a mesh when it has faces).

The readers and writers of one kind share a signature:

- ``dem``: ``read(path, resolution=None, height_range=None) -> (Terrain, layers)`` (layers: the
  extra 2D grids the file holds, such as ``counts`` and ``filled``); ``write(path, terrain, layers)``.
- ``cloud``: ``read(path) -> (N, 3) float64`` (no-return rows kept); ``write(path, points, binary)``.
- ``mesh``: ``read(path) -> (vertices (V, 3), faces (F, 3))``; ``write(path, vertices, faces)``.
- ``scene``: ``read(path) -> (vertices, faces)``, the meshes composed; no writer.

The packages of an extra are imported by the readers themselves (`tracktrav.errors.require`), so a
missing one fails with a one-line message naming the extra, and only when its format is used.

The layers above keep their own tables of `Format` rows and look them up with the same
`find_format` (``formats=``): the cost maps' is `tracktrav.maps.io.COSTMAP_FORMATS`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ...errors import InputError
from . import cloud_npz, geotiff, image, las, meshes, npz, pcd, ply, scene, text

KINDS = {"dem": "DEM", "cloud": "point cloud", "mesh": "mesh", "scene": "scene"}


@dataclass(frozen=True)
class Format:
    """One file format of `FORMATS`."""

    name: str
    kind: str  # a key of `KINDS`, or the name of another layer's kind ("cost map")
    suffixes: tuple[str, ...]  # lower case, with the dot
    read: Callable | None  # None: write only
    write: Callable | None = None  # None: read only
    extra: str | None = None  # the pip extra (``tracktrav[io]``) its reader and writer need
    complete: bool = True  # reads back as what was written (False: a view of it, such as GeoTIFF bands)


# DEMs: one signature for the three readers and the three writers (see the module docstring)

def _read_npz(path, resolution=None, height_range=None):
    terrain = npz.read_npz(path)
    return terrain, npz.read_npz_layers(path, terrain.shape)


def _write_npz(path, terrain, layers):
    npz.write_npz(terrain, path, **(layers or {}))


def _read_png(path, resolution=None, height_range=None):
    return image.read_heightmap(path, height_range=height_range, resolution=resolution), {}


def _write_png(path, terrain, layers):
    image.write_heightmap(path, terrain)  # a PNG holds the heights only


def _read_geotiff(path, resolution=None, height_range=None):
    return geotiff.read_geotiff(path)


def _write_geotiff(path, terrain, layers):
    geotiff.write_geotiff(path, terrain, layers=layers)


def _without_binary(write_points):
    """A cloud writer that has a single encoding, with the ``binary`` argument of the others."""
    def write(path, points, binary=True):
        write_points(path, points)
    return write


FORMATS = (
    Format("terrain NPZ", "dem", (".npz",), _read_npz, _write_npz),
    Format("GeoTIFF", "dem", (".tif", ".tiff"), _read_geotiff, _write_geotiff, extra="io"),
    Format("PNG heightmap", "dem", (".png",), _read_png, _write_png, extra="io", complete=False),  # 16-bit heights only
    Format("PCD", "cloud", (".pcd",), pcd.read_pcd, pcd.write_pcd),
    Format("PLY", "cloud", (".ply",), ply.read_ply, ply.write_ply),
    Format("LAS/LAZ", "cloud", (".las", ".laz"), las.read_las, _without_binary(las.write_las), extra="io"),
    Format("text x y z", "cloud", (".xyz", ".txt", ".csv", ".pts"), text.read_text_points,
           _without_binary(text.write_text_points)),
    Format("cloud NPZ", "cloud", (".npz",), cloud_npz.read_npz_cloud, _without_binary(cloud_npz.write_npz_cloud)),
    Format("mesh (trimesh)", "mesh", meshes.MESH_SUFFIXES, meshes.load_mesh, meshes.save_mesh, extra="io"),
    Format("scene YAML", "scene", scene.SCENE_SUFFIXES, scene.load_scene),
)


def suffixes(*kinds: str) -> tuple[str, ...]:
    """The suffixes of the formats of ``kinds``, in table order, each once."""
    return tuple(dict.fromkeys(s for f in FORMATS if f.kind in kinds for s in f.suffixes))


def find_format(path: Path, kind: str, what: str, *, writing: bool = False, hint: str = "",
                formats: tuple[Format, ...] = FORMATS, accept: Callable[[Format], bool] | None = None) -> Format:
    """The format of ``kind`` in ``formats`` that ``path``'s suffix names: for reading one with a
    reader, for writing one with a writer, and one that ``accept`` takes when it is given.

    Raises
    ------
    InputError
        If no such format exists; the message names ``what`` (the file's role), the suffix, the
        suffixes that would do and ``hint``.
    """
    def usable(fmt: Format) -> bool:
        return (fmt.kind == kind and (fmt.write if writing else fmt.read) is not None
                and (accept is None or accept(fmt)))

    suffix = Path(path).suffix.lower()
    for fmt in formats:
        if suffix in fmt.suffixes and usable(fmt):
            return fmt
    known = " ".join(s for f in formats if usable(f) for s in f.suffixes)
    found = suffix or "(none)"
    if writing:
        raise InputError(f"cannot write {what} to {path}: unsupported format {found}; expected one of {known}{hint}")
    raise InputError(f"{what} {path}: unsupported {KINDS.get(kind, kind)} format {found}; expected one of {known}{hint}")


def existing_file(path, what: str, give: str = "a file") -> Path:
    """``path`` as a `Path` to an existing file, else `InputError` (``what`` names its role:
    "terrain file"; ``give`` says what to give instead of a folder)."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{what} {path} does not exist")
    if path.is_dir():
        raise InputError(f"{what} {path} is a folder; give {give}")
    return path

