"""Divergence guards: a rise in MuJoCo's warning counters or a non-finite state is a `PhysicsError`.

Modelled on dm_control's ``check_invalid_state``: MuJoCo resets a diverged state silently and
only counts a warning, so every step is followed by a look at the counters.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import PhysicsError

_WARNING_NAMES = [name for name in mujoco.mjtWarning.__members__ if name != "mjNWARNING"]


def warning_counts(data: mujoco.MjData) -> np.ndarray:
    """Current value of each MuJoCo warning counter, shape (n_warnings,)."""
    return np.array(data.warning.number[:len(_WARNING_NAMES)])


def check_step(data: mujoco.MjData, before: np.ndarray, state: dict) -> None:
    """Raise `PhysicsError` if a warning counter rose since ``before`` or the state is not finite."""
    now = warning_counts(data)
    if (now > before).any():
        names = ", ".join(_WARNING_NAMES[i] for i in np.nonzero(now > before)[0])
        raise PhysicsError(f"MuJoCo raised {names} at t = {data.time:.3f} s", state)
    # a sum is finite only when every term is: one reduction per array
    if not (np.isfinite(data.qpos.sum()) and np.isfinite(data.qvel.sum())):
        raise PhysicsError(f"the simulation diverged (non-finite state) at t = {data.time:.3f} s", state)
