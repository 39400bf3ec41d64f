"""YAML parsing bounded in time and memory: no aliases, a nesting limit, one-line errors.

`yaml.safe_load` is safe from code execution but not from an "alias bomb" (a few lines of nested
``*aliases`` that expand to 10^9 items) nor from a document nested thousands deep (Python's
recursion limit). Every YAML tracktrav reads goes through `load_yaml`.
"""

from __future__ import annotations

import re

import yaml

from .errors import InputError

MAX_DEPTH = 64  # a robot or scene file is 4 levels deep


class _BoundedLoader(yaml.SafeLoader):
    """`yaml.SafeLoader` that refuses aliases and nesting deeper than `MAX_DEPTH`."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise yaml.YAMLError(f"aliases (*name) are not allowed, line {mark.line + 1}: write the value out")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise yaml.YAMLError(f"nested more than {MAX_DEPTH} levels deep, line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


# YAML 1.1 (PyYAML) reads 1e-7 as text, since its floats need a dot; YAML 1.2 and people read a number
_BoundedLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789"))


def load_yaml(text, where: str):
    """Parse one YAML document from ``text`` (str or bytes) or raise a one-line `InputError`.

    Parameters
    ----------
    text : str or bytes (bytes must be UTF-8).
    where : what the text is, for the message (e.g. ``robot file a.yaml``).
    """
    if isinstance(text, bytes):
        try:
            text = text.decode("utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{where} is not UTF-8 text (byte {exc.start}): save it as UTF-8") from None
    try:
        return yaml.load(text, Loader=_BoundedLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        line = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{where} is not valid YAML: {line}") from None
    except ValueError as exc:  # e.g. an integer beyond Python's 4300-digit conversion limit
        raise InputError(f"{where} holds a value that cannot be read: {str(exc).splitlines()[0][:120]}") from None
