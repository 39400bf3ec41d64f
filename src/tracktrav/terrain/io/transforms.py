"""Rigid transforms from the command line and from files: inline numbers, YAML/JSON calibration
files (as robots keep them: ``{rows: 4, cols: 4, data: [...]}`` under a key), and SLAM pose logs
(CSV rows ``stamp, T00, ..., T23``: the pose nearest to a stamp)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ...errors import InputError
from ..clouds import check_rigid_transform


def _matrix_from_value(value, where: str) -> np.ndarray:
    if isinstance(value, dict):
        if "data" not in value:
            raise InputError(f"{where} must be a matrix: a list of 12/16 numbers, a list of rows, or a mapping "
                             f"with 'data' (and 'rows', 'cols'); got keys {', '.join(map(str, value))}")
        data = value["data"]
        rows, cols = value.get("rows"), value.get("cols")
    else:
        data, rows, cols = value, None, None
    try:
        arr = np.asarray(data, dtype=np.float64)  # numbers kept as strings ('0.707') convert too
    except (TypeError, ValueError):
        raise InputError(f"{where}: matrix entries must be numbers, got {str(data)[:60]!r}") from None
    if rows is not None and cols is not None:
        try:
            arr = arr.reshape(int(rows), int(cols))
        except (TypeError, ValueError):
            raise InputError(f"{where}: 'data' has {arr.size} numbers, not rows x cols = {rows} x {cols}") from None
    return check_rigid_transform(arr, name=where)


def transform_from_file(path, key: str | None = None) -> np.ndarray:
    """The 4 x 4 rigid transform stored in a YAML or JSON file, under ``key`` if given.

    Raises
    ------
    InputError
        If the file is missing or unreadable, ``key`` is unknown (the message lists the keys), no
        key is given but the file holds several matrices, or the matrix is not rigid.
    """
    from ..._yaml import load_yaml

    path = Path(path)
    if not path.is_file():
        raise InputError(f"transform file {path} does not exist")
    text = path.read_text(errors="replace")
    try:
        doc = json.loads(text) if path.suffix.lower() == ".json" else load_yaml(text, f"transform file {path}")
    except (json.JSONDecodeError, RecursionError) as exc:
        raise InputError(f"transform file {path} is not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'} "
                         f"({str(exc).splitlines()[0]})") from None
    if key is not None:
        if not isinstance(doc, dict) or key not in doc:
            keys = ", ".join(map(str, doc)) if isinstance(doc, dict) else "none (the file is not a mapping)"
            raise InputError(f"transform file {path} has no key {key!r}; available keys: {keys}")
        return _matrix_from_value(doc[key], f"{path} key {key!r}")
    if isinstance(doc, dict) and "data" not in doc:
        raise InputError(f"transform file {path} holds several entries; choose one with a key: {', '.join(map(str, doc))}")
    return _matrix_from_value(doc, str(path))


def transform_from_text(spec: str, key: str | None = None) -> np.ndarray:
    """A transform from a CLI argument: 12 or 16 numbers (commas/spaces, row-major) or a file path.

    Raises
    ------
    InputError
        If ``spec`` is neither a file nor 12/16 numbers, or the matrix is not rigid.
    """
    spec = str(spec).strip()
    tokens = [t for t in re.split(r"[,\s;\[\]]+", spec) if t]
    try:
        numbers = [float(t) for t in tokens]
    except ValueError:
        numbers = None
    if numbers is not None and tokens:
        if key is not None:
            raise InputError("a transform key is only used with a transform file, not with inline numbers")
        if len(numbers) not in (12, 16):
            raise InputError(f"an inline transform needs 12 (3x4) or 16 (4x4) numbers, row-major; got {len(numbers)}")
        return check_rigid_transform(numbers)
    path = Path(spec)
    if not path.exists():
        raise InputError(f"transform {spec!r} is neither a file nor 12/16 numbers (a 3x4 or 4x4 matrix, row-major)")
    return transform_from_file(path, key)


def read_poses_csv(path) -> tuple[np.ndarray, np.ndarray]:
    """Read a pose log: rows ``stamp, T00, T01, ..., T23`` (a 3 x 4 matrix, row-major).

    A header row and ``#`` comments are skipped. Returns (stamps (N,), seconds, sorted; poses
    (N, 3, 4)).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"poses file {path} does not exist")
    rows = []
    for k, line in enumerate(path.read_text(errors="replace").splitlines()):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        parts = [p for p in re.split(r"[,\s]+", s) if p]
        try:
            vals = [float(p) for p in parts]
        except ValueError:
            if not rows:
                continue  # header
            raise InputError(f"{path}: line {k + 1} has a value that is not a number") from None
        if len(vals) != 13:
            raise InputError(f"{path}: line {k + 1} has {len(vals)} values; expected 13 (stamp, T00 ... T23)")
        rows.append(vals)
    if not rows:
        raise InputError(f"{path}: no poses; expected rows of stamp, T00 ... T23")
    table = np.asarray(rows)
    order = np.argsort(table[:, 0], kind="stable")
    table = table[order]
    return table[:, 0], table[:, 1:].reshape(-1, 3, 4)


def pose_at_stamp(path, stamp: float, max_gap: float | None = None) -> np.ndarray:
    """The 4 x 4 pose nearest in time to ``stamp`` from a poses CSV (see `read_poses_csv`).

    Parameters
    ----------
    stamp : float, seconds
    max_gap : float, optional
        Largest accepted distance in time to the nearest pose, seconds; default: the stamp only has
        to lie within the log's time span.

    Raises
    ------
    InputError
        If the stamp lies outside the log's span or farther than ``max_gap`` from any pose, or the
        pose is not rigid.
    """
    stamps, poses = read_poses_csv(path)
    t = float(stamp)
    if not np.isfinite(t):
        raise InputError(f"stamp must be a finite number of seconds, got {stamp!r}")
    if t < stamps[0] or t > stamps[-1]:
        raise InputError(f"stamp {t:.9g} lies outside the poses in {path}, which span [{stamps[0]:.9g}, {stamps[-1]:.9g}] s")
    k = int(np.argmin(np.abs(stamps - t)))
    gap = abs(stamps[k] - t)
    if max_gap is not None and gap > max_gap:
        raise InputError(f"the pose nearest to stamp {t:.9g} in {path} is {gap:.3g} s away (more than {max_gap:g} s)")
    return check_rigid_transform(poses[k], name=f"{path} pose at stamp {stamps[k]:.9g}")


def compose_transforms(outer, inner) -> np.ndarray:
    """The 4 x 4 rigid transform applying ``inner`` first, then ``outer`` (``outer @ inner``).

    For a robot log: ``compose_transforms(T_world_base, T_base_sensor)`` = T_world_sensor.
    Both are 3 x 4 or 4 x 4 rigid matrices (checked).
    """
    return check_rigid_transform(outer, name="pose") @ check_rigid_transform(inner, name="transform")
