"""Boundary checks shared by the cost functions (arrays in, `InputError` naming the parameter out)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError


def check_points3(points, name: str, *, allow_empty: bool = True, finite: bool = True) -> np.ndarray:
    """Return ``points`` as a C-contiguous float64 array of shape (K, 3) of finite coordinates.

    An empty input (``[]`` or shape (0, 3)) gives shape (0, 3) when ``allow_empty``. With
    ``finite=False`` the finiteness test is left to the caller (see `check_finite_points3`).
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numeric (x, y, z) rows, got {type(points).__name__}") from None
    if arr.size == 0 and arr.ndim <= 2 and (arr.ndim < 2 or arr.shape[1] in (0, 3)):
        arr = arr.reshape(0, 3)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (P, 3) of (x, y, z) rows in metres, got shape {arr.shape}")
    if arr.shape[0] == 0 and not allow_empty:
        raise InputError(f"{name} must hold at least one point, got shape {arr.shape}")
    if finite:
        check_finite_points3(arr, name)
    return np.ascontiguousarray(arr)


def check_finite_points3(arr: np.ndarray, name: str) -> None:
    """Raise `InputError` naming the first row of ``arr`` (K, 3) with a NaN or inf."""
    if not np.isfinite(arr).all():  # (the row-wise test is slow: only on failure)
        bad = ~np.isfinite(arr).all(axis=1)
        raise InputError(f"{name} must be finite, got NaN or inf in row {int(np.flatnonzero(bad)[0])}")


def check_vector3(value, name: str) -> np.ndarray:
    """Return ``value`` as a finite float64 array of shape (3,)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be three numbers (x, y, z), got {value!r}") from None
    if arr.shape != (3,):
        raise InputError(f"{name} must have shape (3,) (x, y, z), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} must be finite, got {value!r}")
    return np.ascontiguousarray(arr)
