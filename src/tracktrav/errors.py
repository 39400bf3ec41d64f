"""The exception hierarchy: one root, one class per kind of failure."""

from __future__ import annotations


class TracktravError(Exception):
    """Root of every error tracktrav raises on purpose."""


class InputError(TracktravError, ValueError):
    """Bad user input: the message says what was wrong, where, and what would be right."""


class PhysicsError(TracktravError, RuntimeError):
    """The simulation diverged or raised MuJoCo's warning counters.

    Parameters
    ----------
    message : str
        What went wrong.
    state : dict, optional
        The prescribed state (x, y, yaw) and any context needed to reproduce it.
    """

    def __init__(self, message: str, state: dict | None = None):
        self.state = dict(state or {})
        if self.state:
            items = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.state.items())
            message = f"{message} (state: {items})"
        super().__init__(message)


class MissingExtraError(TracktravError, ImportError):
    """An optional dependency is missing; the message names the extra to install."""

    def __init__(self, package: str, extra: str):
        super().__init__(f"{package} is needed for this; install it with: pip install 'tracktrav[{extra}]'")


def require(module: str, extra: str):
    """Import an optional dependency or raise `MissingExtraError` naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(module.split(".")[0], extra) from exc
