"""`check_*` helpers used at public boundaries: convert, validate, and name the parameter on failure."""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError


def check_finite_float(value, name: str) -> float:
    """Return ``value`` as a finite float or raise `InputError` naming ``name``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise InputError(f"{name} must be finite, got {value!r}")
    return out


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float > 0 or raise `InputError`."""
    out = check_finite_float(value, name)
    if out <= 0:
        raise InputError(f"{name} must be > 0, got {value!r}")
    return out


def check_non_negative(value, name: str) -> float:
    """Return ``value`` as a float >= 0 or raise `InputError`."""
    out = check_finite_float(value, name)
    if out < 0:
        raise InputError(f"{name} must be >= 0, got {value!r}")
    return out


def check_states(states, name: str = "states") -> np.ndarray:
    """Return ``states`` as a float64 array of shape (N, 3) holding (x, y, yaw)."""
    try:
        arr = np.asarray(states, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numeric (x, y, yaw) rows, got {type(states).__name__}") from None
    if arr.ndim == 1 and arr.shape[0] == 3:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InputError(f"{name} must have shape (N, 3) of (x, y, yaw), got shape {arr.shape}")
    return arr
