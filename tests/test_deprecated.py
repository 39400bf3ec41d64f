"""Time fields renamed from seconds to milliseconds keep their old name for one release: reading
it (or passing it to the constructor) warns and gives the value in seconds."""

import numpy as np
import pytest

from tracktrav._deprecated import renamed_field
from tracktrav.learn.run import GenerateStats
from tracktrav.maps.site import SiteRun
from tracktrav.plan.evaluate import StateEvaluator
from tracktrav.plan.search import SearchResult
from tracktrav.ros2.window import SolveReport
from tracktrav.viz.render import Picture

# (an instance with its time in ms, the old name, the new name): each old field held seconds
RENAMED = [
    (lambda: Picture("p.png", "matplotlib", 1250.0), "seconds", "wall_ms"),
    (lambda: SearchResult(True, "", [], 1.0, np.zeros(0, np.int64), 0, 1250.0), "seconds", "wall_ms"),
    (lambda: SolveReport(4, 0, 0, 1250.0, {}), "seconds", "wall_ms"),
    (lambda: SiteRun("m.zarr", None, "local", 1, wall_ms=1250.0), "seconds", "wall_ms"),
    (lambda: GenerateStats(8, 0, 8, 1250.0), "seconds", "wall_ms"),
    (lambda: GenerateStats(8, 0, 8, 0.0, first_chunk_ms=1250.0), "first_chunk_seconds", "first_chunk_ms"),
]


@pytest.mark.parametrize("make, old, new", RENAMED, ids=lambda v: v if isinstance(v, str) else "")
def test_the_old_seconds_field_warns_and_reads_the_new_one_in_seconds(make, old, new):
    item = make()
    assert getattr(item, new) == 1250.0
    with pytest.warns(DeprecationWarning, match=rf"{type(item).__name__}\.{old} is deprecated: use "
                                                 rf"{type(item).__name__}\.{new} \(one time unit: milliseconds"):
        assert getattr(item, old) == pytest.approx(1.25, rel=1e-15)


def test_an_old_keyword_is_converted_to_milliseconds():
    with pytest.warns(DeprecationWarning, match=r"Picture\(seconds=...\) is deprecated: use wall_ms="):
        picture = Picture("p.png", "matplotlib", seconds=0.5)
    assert picture.wall_ms == pytest.approx(500.0, rel=1e-15)


def test_a_dict_of_stage_times_is_converted_key_by_key():
    stats = GenerateStats(8, 0, 8, 0.0, stage_ms={"patch": 30.0, "write": 2.0})
    with pytest.warns(DeprecationWarning, match="GenerateStats.stage_seconds is deprecated: use GenerateStats.stage_ms"):
        assert stats.stage_seconds == pytest.approx({"patch": 0.03, "write": 0.002}, rel=1e-15)
    assert stats.stage_ms == {"patch": 30.0, "write": 2.0}  # the field itself untouched


def test_the_planner_evaluator_keeps_seconds_as_an_alias_of_solver_ms():
    evaluator = object.__new__(StateEvaluator)  # the alias alone; building one needs a terrain and a robot
    evaluator.solver_ms = 40.0
    with pytest.warns(DeprecationWarning, match="StateEvaluator.seconds is deprecated: use StateEvaluator.solver_ms"):
        assert evaluator.seconds == pytest.approx(0.04, rel=1e-15)


def test_a_plain_rename_keeps_the_value():
    from dataclasses import dataclass

    @dataclass
    class Box:
        rest: int

    renamed_field(Box, "valid", "rest")
    with pytest.warns(DeprecationWarning, match=r"Box.valid is deprecated: use Box.rest$"):
        assert Box(3).valid == 3
