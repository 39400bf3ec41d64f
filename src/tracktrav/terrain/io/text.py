"""XYZ / CSV text point clouds: one point a line, comma- or whitespace-separated.

An optional header line names the columns; ``x``, ``y`` and ``z`` are taken by name if present,
else the first three columns. Lines starting with ``#`` or ``//`` are comments.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError


def read_text_points(path) -> np.ndarray:
    """Read (x, y, z) from a text cloud, shape (N, 3), float64 metres.

    Raises
    ------
    InputError
        On an empty file, rows with fewer than three values, or values that are not numbers.
    """
    path = Path(path)
    lines = [ln.strip() for ln in path.read_text(errors="replace").splitlines()]
    lines = [ln for ln in lines if ln and not ln.startswith(("#", "//"))]
    if not lines:
        raise InputError(f"{path}: empty point cloud file; expected lines of x y z")
    delim = "," if "," in lines[0] else None
    split = (lambda s: [t.strip() for t in s.split(",")]) if delim else str.split
    first = split(lines[0])
    cols = [0, 1, 2]
    try:
        [float(t) for t in first]
    except ValueError:  # a header row
        names = [t.strip().strip('"').lower() for t in first]
        if all(a in names for a in "xyz"):
            cols = [names.index(a) for a in "xyz"]
        lines = lines[1:]
        if not lines:
            raise InputError(f"{path}: point cloud file has a header but no points")
    out = np.empty((len(lines), 3))
    for k, ln in enumerate(lines):
        parts = split(ln)
        if len(parts) <= max(cols):
            raise InputError(f"{path}: line {k + 1} of the points has {len(parts)} value(s); expected at least "
                             f"{max(cols) + 1} (x y z)")
        try:
            out[k] = [float(parts[c]) for c in cols]
        except ValueError:
            raise InputError(f"{path}: line {k + 1} of the points has a value that is not a number: {ln[:60]!r}") from None
    return out


def write_text_points(path, points) -> None:
    """Write points of shape (N, 3) as text: comma-separated with an ``x,y,z`` header for `.csv`,
    space-separated otherwise."""
    path = Path(path)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if path.suffix.lower() == ".csv":
        np.savetxt(path, pts, fmt="%.17g", delimiter=",", header="x,y,z", comments="")
    else:
        np.savetxt(path, pts, fmt="%.17g")
