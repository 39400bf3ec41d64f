"""`check_*` helpers used at public boundaries: convert, validate, and name the parameter on failure."""

from __future__ import annotations

import math
import os

import numpy as np

from .errors import InputError, quote


def check_finite_float(value, name: str) -> float:
    """Return ``value`` as a finite float or raise `InputError` naming ``name``."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {quote(value)}") from None
    except OverflowError:  # an int too big for a float
        raise InputError(f"{name} must be a finite number, got {quote(value)}") from None
    if not math.isfinite(out):
        raise InputError(f"{name} must be finite, got {quote(value)}")
    return out


def check_positive(value, name: str) -> float:
    """Return ``value`` as a float > 0 or raise `InputError`."""
    out = check_finite_float(value, name)
    if out <= 0:
        raise InputError(f"{name} must be > 0, got {quote(value)}")
    return out


def check_non_negative(value, name: str) -> float:
    """Return ``value`` as a float >= 0 or raise `InputError`."""
    out = check_finite_float(value, name)
    if out < 0:
        raise InputError(f"{name} must be >= 0, got {quote(value)}")
    return out


#: The two stabilisers of `tracktrav.assess` (``method=``): MuJoCo and the quasi-static solver.
METHODS = ("physics", "quasistatic")


def check_method(method) -> str:
    """Return ``method`` if it names a stabiliser (`METHODS`), else raise `InputError`."""
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    return method








def check_weights(weights) -> tuple[float, float, float]:
    """Return the weights (o_r, o_p, o_y) of O as floats >= 0 with a positive sum.

    ``weights`` is a sequence of three numbers or an object with ``roll``, ``pitch`` and ``yaw``
    attributes (`tracktrav.robot.CostWeights`).
    """
    if all(hasattr(weights, a) for a in ("roll", "pitch", "yaw")):
        weights = (weights.roll, weights.pitch, weights.yaw)
    if isinstance(weights, (str, bytes)):
        raise InputError(f"weights must be three numbers (o_r, o_p, o_y), got {weights!r}")
    try:
        values = tuple(float(w) for w in weights)
    except (TypeError, ValueError):
        raise InputError(f"weights must be three numbers (o_r, o_p, o_y), got {weights!r}") from None
    if len(values) != 3:
        raise InputError(f"weights must be three numbers (o_r, o_p, o_y), got {len(values)}")
    if not all(math.isfinite(w) for w in values):
        raise InputError(f"weights must be finite, got {values}")
    if any(w < 0 for w in values):
        raise InputError(f"weights must be >= 0 (o_r, o_p, o_y), got {values}")
    if sum(values) <= 0:
        raise InputError(f"weights must have a positive sum (at least one angle must count), got {values}")
    return values






#: |yaw| beyond this (rad) holds no angle any more (its float spacing exceeds a degree): refused.
YAW_LIMIT = 1e6


def check_state(x, y, yaw) -> tuple[float, float, float]:
    """One prescribed state (x, y, yaw) as finite floats, |yaw| <= `YAW_LIMIT`; `InputError` otherwise."""
    x, y = check_finite_float(x, "x"), check_finite_float(y, "y")
    return x, y, check_magnitude(yaw, "yaw", YAW_LIMIT, " rad")


def usable_states(states: np.ndarray) -> np.ndarray:
    """(N,) bool: rows of finite numbers with |yaw| <= `YAW_LIMIT` (the others are invalid rows)."""
    return np.isfinite(states).all(axis=1) & (np.abs(states[:, 2]) <= YAW_LIMIT)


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


def check_magnitude(value, name: str, limit: float, unit: str = "") -> float:
    """Return ``value`` as a finite float with |value| <= ``limit`` or raise `InputError`.

    Bigger numbers are never meaningful here (a 1e308 m coordinate) and overflow later arithmetic.
    """
    out = check_finite_float(value, name)
    if abs(out) > limit:
        raise InputError(f"{name} must be within +/-{limit:g}{unit}, got {quote(value)}")
    return out


def available_memory() -> int:
    """Bytes of memory this process may still use: MemAvailable of /proc/meminfo, else the physical size."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 1 << 34  # 16 GiB when nothing can be asked


def format_bytes(n: float) -> str:
    """``n`` bytes as ``1.5 GiB`` (binary units)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.3g} EiB"


def check_memory(nbytes: float, what: str, hint: str = "") -> None:
    """Raise `InputError` when ``what`` needs more than the memory available (an estimate, bytes).

    Called before allocating, so an impossible request ends in one line saying how much it would
    need instead of a `MemoryError` (or the machine swapping) minutes later.
    """
    nbytes = float(nbytes)
    available = available_memory()
    if not math.isfinite(nbytes) or nbytes > available:
        need = format_bytes(nbytes) if math.isfinite(nbytes) else "an unbounded amount"
        raise InputError(f"{what} would need {need} of memory and {format_bytes(available)} is available"
                         + (f": {hint}" if hint else ""))


def npz_failure_reason(path, exc: BaseException) -> str:
    """A short reason why numpy could not read the `.npz` ``path``, without numpy's advice to
    set ``allow_pickle=True`` (never right for a file from elsewhere)."""
    import zipfile

    if not zipfile.is_zipfile(path):
        return "not an .npz (zip) archive: damaged, or another format"
    if "pickle" in str(exc):
        return "a member is not a plain numeric array"
    text = str(exc).strip()
    return text.splitlines()[0][:100] if text else type(exc).__name__
