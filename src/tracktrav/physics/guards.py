"""Divergence guards: a rise in MuJoCo's warning counters or a non-finite state is a `PhysicsError`.

Modelled on dm_control's ``check_invalid_state``: MuJoCo resets a diverged state silently and
only counts a warning, so every step is followed by a look at the counters.

MuJoCo's own warning handler prints ``WARNING: ...`` on stderr and appends to ``MUJOCO_LOG.TXT``
in the current folder; importing this module replaces it with one that keeps the last messages,
and `check_step` puts the latest into its `PhysicsError`: one line, no file.
"""

from __future__ import annotations

import collections

import mujoco
import numpy as np

from ..errors import PhysicsError

_WARNING_NAMES = [name for name in mujoco.mjtWarning.__members__ if name != "mjNWARNING"]
_messages: collections.deque[str] = collections.deque(maxlen=8)


def _keep_warning(text) -> None:
    _messages.append(" ".join(str(text).split()))


mujoco.set_mju_user_warning(_keep_warning)


def last_warning() -> str:
    """The latest message of MuJoCo's warning handler ('' when none came since the last call)."""
    text = _messages[-1] if _messages else ""
    _messages.clear()
    return text


def warning_counts(data: mujoco.MjData) -> np.ndarray:
    """Current value of each MuJoCo warning counter, shape (n_warnings,)."""
    return np.array(data.warning.number[:len(_WARNING_NAMES)])


def check_step(data: mujoco.MjData, before: np.ndarray, state: dict) -> None:
    """Raise `PhysicsError` if a warning counter rose since ``before`` or the state is not finite."""
    now = warning_counts(data)
    if (now > before).any():
        names = ", ".join(_WARNING_NAMES[i] for i in np.nonzero(now > before)[0])
        detail = last_warning()
        raise PhysicsError(f"MuJoCo raised {names} at t = {data.time:.3f} s" + (f" ({detail})" if detail else ""),
                           state)
    # a sum is finite only when every term is: one reduction per array
    if not (np.isfinite(data.qpos.sum()) and np.isfinite(data.qvel.sum())):
        raise PhysicsError(f"the simulation diverged (non-finite state) at t = {data.time:.3f} s", state)
