"""``python -m tracktrav``: the command line."""

from .cli import run

run()
