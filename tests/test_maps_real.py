"""Cost maps and arcs through the real `tracktrav.assess_many`, both stabilisers, on small maps.

Oracle: on a plane of slope b rising along +x, a robot at yaw 0 has pitch -b and roll 0, at yaw 90
deg roll -b (its left side, towards -x, is lower), at 180 deg pitch +b, at 270 deg roll +b (docs/conventions.md).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import reason_at
from tracktrav import RobotModel, Terrain
from tracktrav.cli import app, main
from tracktrav.maps import CostMap, candidate_arcs, cost_map
from tracktrav.terrain import generators

SLOPE = math.radians(10)


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def qs_map(talos):
    # 2.2 m at 0.1 m: the robot (0.9 m margin) fits on the 5 x 5 centre cells
    return cost_map(generators.plane(2.2, 0.1, slope=SLOPE), talos, yaws=4, method="quasistatic")


def test_quasistatic_map_on_a_plane_matches_the_slope(qs_map):
    cm = qs_map
    fits = cm.fits
    assert fits.sum() == 25 and cm.rest[:, fits].all() and not cm.rest[:, ~fits].any()
    deg = np.degrees
    expected = [(-SLOPE, 0.0), (0.0, -SLOPE), (SLOPE, 0.0), (0.0, SLOPE)]  # (pitch, roll) per yaw
    for k, (pitch, roll) in enumerate(expected):
        np.testing.assert_allclose(deg(cm["pitch"][k][fits]), deg(pitch), atol=0.1)
        np.testing.assert_allclose(deg(cm["roll"][k][fits]), deg(roll), atol=0.1)
    # translation invariance on a plane: z follows the plane, G, O, A are the same in every cell
    X, _ = cm.xy_grid()
    for k in range(4):
        offset = cm["z"][k][fits] - math.tan(SLOPE) * X[fits]
        assert np.ptp(offset) < 2e-3
        for cost in ("G", "O", "A"):
            assert np.ptp(cm[cost][k][fits]) < 2e-3, cost
    # O with unit weights and no drift: (1 - cos b) / 3 at every yaw
    np.testing.assert_allclose(cm["worst_O"][fits], (1 - math.cos(SLOPE)) / 3, atol=2e-4)
    assert (cm["unstable_fraction"][fits] == 0).all() and (cm["valid_fraction"][fits] == 1).all()
    assert np.isfinite(cm["best_yaw"][fits]).all() and np.isnan(cm["best_yaw"][~fits]).all()
    for f in cm.flipper_names:
        assert np.isfinite(cm[f"flipper_{f}"][:, fits]).all()


def test_physics_map_agrees_with_quasistatic(talos, qs_map):
    # 1.8 m at 0.1 m: a single cell where the robot fits, two yaws, in this process
    t = generators.plane(1.8, 0.1, slope=SLOPE)
    cm = cost_map(t, talos, yaws=2, method="physics", workers=1)
    assert cm.fits.sum() == 1 and cm.rest.sum() == 2 and cm.method == "physics"
    r, c = np.argwhere(cm.fits)[0]
    np.testing.assert_allclose(np.degrees(cm["pitch"][:, r, c]), [-10.0, 10.0], atol=0.5)
    np.testing.assert_allclose(np.degrees(cm["roll"][:, r, c]), [0.0, 0.0], atol=0.5)
    qs = qs_map["A"][[0, 2]][:, 11, 11]  # the same yaws (0 and 180 deg), centre cell of the quasistatic map
    np.testing.assert_allclose(cm["A"][:, r, c], qs, atol=0.05)


def test_quasistatic_map_over_a_hole_completes(talos):
    t = generators.plane(4.0, 0.1)
    h = t.heights.copy()
    h[19:22, 19:22] = np.nan  # 0.3 m hole at the centre
    cm = cost_map(Terrain(h, 0.1, t.origin), talos, yaws=2, stride=2)
    X, Y = cm.xy_grid()
    d = np.hypot(X, Y)
    fits = cm.fits
    assert not cm.rest[:, fits & (d < 0.2)].any()
    reasons = {reason_at(cm, 0, r, c) for r, c in np.argwhere(fits & (d < 0.2))}
    assert len(reasons) == 1 and reasons.pop() != ""
    far = fits & (d > talos.reach + 0.15 + 0.3)  # clear of the hole by the solver's footprint (reach + margin)
    assert far.any() and cm.rest[:, far].all()


def test_arcs_with_both_methods(talos):
    t = generators.step(3.0, 0.05, height=0.1, position=0.3)
    fan = candidate_arcs(t, talos, -0.2, 0.0, 0.0, arcs=3, length=0.3, curvature=(-1, 1), step=0.1)
    assert fan.rest.all() and fan.states.shape == (3, 3, 3)
    assert fan.to_dict()["arcs"][0]["rank"] == 1
    json.dumps(fan.to_dict(), allow_nan=False)
    ph = candidate_arcs(t, talos, -0.2, 0.0, 0.0, arcs=1, length=0.1, curvature=(0, 0), step=0.1, method="physics",
                        workers=1)
    assert ph.rest.all() and ph.method == "physics"
    np.testing.assert_allclose(ph.A[0], fan.A[1, :1], atol=0.05)


def test_cli_map_with_the_real_solver(capsys, tmp_path):
    generators.plane(2.2, 0.1, slope=SLOPE).save(tmp_path / "dem.npz")
    if "map" not in {c.name for c in app.registered_commands}:
        from tracktrav.cli import maps as cli_maps

        before = list(app.registered_commands)
        cli_maps.register(app)
    else:
        before = None
    try:
        code = main(["map", str(tmp_path / "dem.npz"), "--robot", "talos", "--yaws", "4", "--no-tif", "-o",
                     str(tmp_path / "m.npz")])
    finally:
        if before is not None:
            app.registered_commands[:] = before
    out, err = capsys.readouterr()
    assert code == 0, err
    cm = CostMap.load(tmp_path / "m.npz")
    assert cm.rest.sum() == 100 and "100 states (robot fits) done in" in out and "100 valid (100.0%)" in out
    assert (tmp_path / "m_A.png").exists()
