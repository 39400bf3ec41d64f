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


_QUOTE_LIMIT = 60


def quote(value, limit: int = _QUOTE_LIMIT) -> str:
    """``repr(value)`` bounded in time and length, for quoting a user's value in a message.

    Nested containers are cut at a few levels and items (`reprlib`), so quoting a value built
    from YAML aliases or a 10^6-digit number costs microseconds, and the text is cut at ``limit``
    characters with ``...`` (one line: newlines are escaped by repr).
    """
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset = 3, 4, 4, 4, 4
    r.maxstring, r.maxother, r.maxlong = limit, limit, 40
    try:
        text = r.repr(value)
    except Exception:  # e.g. int -> str beyond Python's digit limit, or a broken __repr__
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."
