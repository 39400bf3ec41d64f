"""Renamed public names kept for one release as aliases that warn (`DeprecationWarning`)."""

from __future__ import annotations

import functools
import warnings


def renamed_field(cls: type, old: str, new: str, why: str = "") -> type:
    """Give ``cls`` (a dataclass whose field ``old`` is now ``new``) a read-only attribute ``old``
    and a constructor keyword ``old=``, both warning and standing for ``new``; returns ``cls``."""
    message = f"{cls.__name__}.{old} is deprecated: use {cls.__name__}.{new}" + (f" ({why})" if why else "")

    def alias(self):
        warnings.warn(message, DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    alias.__doc__ = f"Deprecated alias of `{new}`."
    setattr(cls, old, property(alias))
    init = cls.__init__

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        if old in kwargs:
            warnings.warn(f"{cls.__name__}({old}=...) is deprecated: use {new}=", DeprecationWarning, stacklevel=2)
            kwargs[new] = kwargs.pop(old)
        init(self, *args, **kwargs)

    cls.__init__ = __init__
    return cls
