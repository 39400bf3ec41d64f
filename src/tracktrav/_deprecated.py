"""Renamed public names kept for one release as aliases that warn (`DeprecationWarning`)."""

from __future__ import annotations

import dataclasses
import functools
import warnings


def renamed_field(cls: type, old: str, new: str, why: str = "", scale: float = 1.0) -> type:
    """Give ``cls`` (whose field or attribute ``old`` is now ``new``) a read-only attribute ``old``
    and, for a dataclass, a constructor keyword ``old=``, both warning and standing for ``new``;
    returns ``cls``.

    ``scale`` converts units where the rename changed them: ``old == new * scale`` (a field in
    seconds renamed to milliseconds has ``scale=1e-3``; a dict's values are scaled)."""
    unit = "" if scale == 1.0 else f"; {old} = {new} * {scale:g}"
    message = f"{cls.__name__}.{old} is deprecated: use {cls.__name__}.{new}" + (f" ({why}{unit})" if why or unit
                                                                                 else "")

    def alias(self):
        warnings.warn(message, DeprecationWarning, stacklevel=2)
        return _scaled(getattr(self, new), scale)

    alias.__doc__ = f"Deprecated alias of `{new}`" + (f" times {scale:g}." if scale != 1.0 else ".")
    setattr(cls, old, property(alias))
    if not dataclasses.is_dataclass(cls):
        return cls
    init = cls.__init__

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        if old in kwargs:
            warnings.warn(f"{cls.__name__}({old}=...) is deprecated: use {new}=" + (f" ({why}{unit})" if why or unit
                                                                                    else ""),
                          DeprecationWarning, stacklevel=2)
            kwargs[new] = _scaled(kwargs.pop(old), 1.0 / scale)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls


def _scaled(value, scale: float):
    """``value * scale``; for a dict, a new dict of its values scaled; ``value`` itself for scale 1."""
    if scale == 1.0:
        return value
    if isinstance(value, dict):
        return {k: v * scale for k, v in value.items()}
    return value * scale
