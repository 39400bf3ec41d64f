"""The one stabiliser contract: ``stable_states(terrain, robot, states, options) -> StableStates`` for
both methods, through the pipeline's one dispatcher; a single state is a batch of one."""

from __future__ import annotations

import numpy as np
import pytest

from tracktrav.errors import InputError
from tracktrav.pipeline import assess, stable_states
from tracktrav.result import StableStates
from tracktrav.robot.model import RobotModel
from tracktrav.status import Status
from tracktrav.terrain import generators as gen

STATES = [(0.0, 0.0, 0.0), (1.9, 0.0, 0.0)]  # a rest, and a state off the 4 m map


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.mark.parametrize("method", ["quasistatic", "physics"])
def test_both_methods_answer_in_one_shape(talos, method):
    terrain = gen.plane(4.0, 0.05)
    b = stable_states(terrain, talos, STATES, method=method, workers=1)
    assert isinstance(b, StableStates) and b.method == method and len(b) == 2
    assert b.status == [Status.REST, Status.INVALID] and b.valid.tolist() == [True, False]
    assert b.rest.tolist() == [True, False] and "off map" in b.reason[1]
    assert b.flipper_angles.shape == (2, talos.n_flippers) and b.com.shape == (2, 3)
    assert set(b.timings) >= {"stabilize"} and np.isfinite(b.timings["stabilize"][0])
    assert np.isnan(b.z[1]) and np.isfinite(b.z[0])
    row = b.row(0)
    assert row.status == Status.REST and len(row.underside) > 0 and row.vicinity is not None
    # a single assessment is the batch of one, to the bit
    a = assess(terrain, talos, *STATES[0], method=method)
    assert (a.z, a.roll, a.pitch) == (b.z[0], b.roll[0], b.pitch[0])
    assert a.valid and a.rest and a.to_dict()["status"] == "rest"
    with pytest.raises(InputError, match="off map"):
        stable_states(terrain, talos, STATES[1:], method=method, workers=1, strict=True)


def test_the_batch_has_the_single_answers_spread_and_support_polygon(talos):
    from tracktrav.pipeline import add_support_polygons, assess_many

    terrain = gen.rough(4.0, 0.05, roughness=0.05, correlation_length=0.3, rng=3)
    states = [(0.2, -0.1, 0.4), (-0.3, 0.2, 2.0), (1.9, 0.0, 0.0)]
    b = assess_many(terrain, talos, states, method="quasistatic", options={"perturb": 2})
    assert b.support_polygon[0] is None and len(b.support_polygon[2]) == 0  # computed on request only
    add_support_polygons(b)
    for i in (0, 1):
        a = assess(terrain, talos, *states[i], method="quasistatic", options={"perturb": 2})
        assert b.spread[i] == a.spread and np.isfinite(a.spread)
        np.testing.assert_array_equal(b.support_polygon[i], a.support_polygon)
        np.testing.assert_array_equal(b.tipover_angles[i], a.tipover_angles)
    assert np.isnan(b.spread[2]) and b.rest.tolist() == [s == Status.REST for s in b.status]
