"""The one place the maps layer calls the pipeline (so tests can stand in for it)."""

from __future__ import annotations


def run_batch(terrain, robot, states, *, method, options, workers):
    """`tracktrav.assess_many` on ``states`` (N, 3); returns its `BatchAssessment`."""
    from .. import assess_many  # the stabilisers are imported only when a map is computed

    return assess_many(terrain, robot, states, method=method, options=options, workers=workers)
