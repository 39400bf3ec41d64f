"""`tracktrav assess` and `tracktrav demo`."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Add the top-level assess/demo commands to ``app``."""
