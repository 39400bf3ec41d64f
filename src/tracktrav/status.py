"""`Status`: what became of a prescribed state, one name for every layer (docs/conventions.md).

A string-valued enum (`enum.StrEnum`): ``Status.REST == "rest"``, ``str(Status.REST) == "rest"``
and ``json.dumps(Status.REST) == '"rest"'``, so JSON, CSV and map files spell the statuses as they
always did. `tracktrav.result.STATUSES` describes each one.
"""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """The outcome of one prescribed state; anything but `REST` is not traversable.

    `INVALID` is a row the stabiliser could not assess at all (off the map, on unknown cells, not
    finite, or a failure of that one state): it has no values, and its reason says why.
    """

    REST = "rest"
    NOT_CONVERGED = "not_converged"
    TIPPED_OVER = "tipped_over"
    LEFT_TERRAIN = "left_terrain"
    SLIDES = "slides"
    INVALID = "invalid"


#: the statuses whose row holds a stable state with values (pose, angles, costs): `StableStates.valid`
WITH_VALUES = frozenset({Status.REST, Status.NOT_CONVERGED, Status.TIPPED_OVER, Status.SLIDES})
