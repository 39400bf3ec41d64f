"""The result vocabulary: one `Status` enum, spelled in JSON as the plain strings it always was."""

from __future__ import annotations

import json

from tracktrav.result import STATUSES
from tracktrav.status import WITH_VALUES, Status


def test_statuses_are_the_enum_and_serialise_as_their_names():
    assert set(STATUSES) == set(Status) - {Status.INVALID}
    assert json.dumps([Status.REST, Status.TIPPED_OVER]) == '["rest", "tipped_over"]'
    assert f"{Status.SLIDES}" == str(Status.SLIDES) == "slides"
    assert Status("not_converged") is Status.NOT_CONVERGED  # files read back to the enum


def test_only_rows_with_a_stable_state_have_values():
    assert Status.LEFT_TERRAIN not in WITH_VALUES and Status.INVALID not in WITH_VALUES
    assert Status.REST in WITH_VALUES and Status.SLIDES in WITH_VALUES
