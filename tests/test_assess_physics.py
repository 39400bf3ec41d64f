"""Analytic oracles of the physics pipeline (Algorithms 1 and 2 + costs), for both presets."""

import dataclasses
import json
import math

import numpy as np
import pytest

import tracktrav
from tracktrav import AssessOptions, InputError, PhysicsError, RobotModel, Terrain
from tracktrav.costs import orientation_cost
from tracktrav.terrain import generators

from conftest import assert_angle_close

PRESETS = ["talos", "scout"]


@pytest.fixture(scope="module")
def flat():
    return generators.plane(3.0, 0.05)


def predicted_flipper_contact_angle(robot, flipper):
    """Flat ground, chassis level: the tip wheel touches when L sin(alpha) + r_tip = pivot height."""
    track = robot.tracks[0]
    pivot_height = flipper.pivot[2] - (track.axle_height - track.wheel_radius)
    return math.asin((pivot_height - flipper.radius_tip) / flipper.length)


@pytest.mark.parametrize("name", PRESETS)
def test_flat_ground_rests_level_at_the_geometric_height_with_flippers_in_contact(flat, name):
    robot = RobotModel.load(name)
    a = tracktrav.assess(flat, robot, 0.02, -0.03, math.radians(30))
    assert a.converged
    assert_angle_close(a.roll, 0.0, 0.2, "roll")
    assert_angle_close(a.pitch, 0.0, 0.2, "pitch")
    wheel = robot.tracks[0].wheel_radius
    assert a.z == pytest.approx(wheel, abs=1.5e-3)  # soft contacts sink well under a millimetre or so
    for f, angle, contact in zip(robot.flippers, a.flipper_angles, a.flipper_in_contact):
        assert contact
        assert_angle_close(angle, predicted_flipper_contact_angle(robot, f), 0.5, f.name)
    assert a.O < 1e-5
    assert abs(a.dx) < 2e-3 and abs(a.dy) < 2e-3


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("slope_deg", [5, 15, 25])
def test_facing_up_a_plane_pitch_is_minus_the_slope(name, slope_deg):
    terrain = generators.plane(3.0, 0.05, slope=math.radians(slope_deg), aspect=math.radians(40))
    a = tracktrav.assess(terrain, RobotModel.load(name), 0.0, 0.0, math.radians(40))
    assert a.converged
    assert_angle_close(a.pitch, -math.radians(slope_deg), 0.5, "pitch")
    assert_angle_close(a.roll, 0.0, 0.5, "roll")


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("side, sign", [(90, 1), (-90, -1)])
def test_across_a_plane_roll_is_the_slope_with_the_higher_side_positive(name, side, sign):
    # the plane rises towards yaw + side: left side (side = +90) higher gives positive roll
    terrain = generators.plane(3.0, 0.05, slope=math.radians(15), aspect=math.radians(side))
    a = tracktrav.assess(terrain, RobotModel.load(name), 0.0, 0.0, 0.0)
    assert_angle_close(a.roll, sign * math.radians(15), 0.5, "roll")
    assert_angle_close(a.pitch, 0.0, 0.5, "pitch")


def test_orientation_cost_is_eq_2_of_the_returned_angles():
    terrain = generators.rough(3.0, 0.05, roughness=0.04, rng=5)
    robot = RobotModel.load("talos")
    a = tracktrav.assess(terrain, robot, 0.1, 0.0, 0.4, options={"weights": (1.0, 2.0, 3.0)})
    expected = (1 * (1 - math.cos(a.roll)) + 2 * (1 - math.cos(a.pitch)) + 3 * (1 - math.cos(a.dyaw))) / 6
    assert a.O == pytest.approx(expected, rel=1e-12)
    assert a.O == pytest.approx(float(orientation_cost(a.roll, a.pitch, a.dyaw, (1.0, 2.0, 3.0))))


@pytest.mark.parametrize("name", PRESETS)
def test_flat_ground_tipover_angles_are_atan_of_distance_over_height(flat, name):
    a = tracktrav.assess(flat, RobotModel.load(name), 0.0, 0.0, 0.0)
    poly, com = a.support_polygon, a.com
    assert len(poly) >= 4 and len(a.tipover_angles) == len(poly)
    for i, angle in enumerate(a.tipover_angles):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        edge = (q - p)[:2] / np.linalg.norm((q - p)[:2])
        rel = com[:2] - p[:2]
        distance = abs(edge[0] * rel[1] - edge[1] * rel[0])
        height = com[2] - (p[2] + q[2]) / 2
        assert angle == pytest.approx(math.atan2(distance, height), abs=math.radians(0.3))
    assert a.A == pytest.approx(1 - math.sin(min(a.tipover_angles)))


def test_angle_stability_cost_grows_with_the_cross_slope():
    robot = RobotModel.load("talos")
    costs = []
    for slope in (0, 10, 20, 30):
        terrain = generators.plane(3.0, 0.05, slope=math.radians(slope), aspect=math.radians(90))
        costs.append(tracktrav.assess(terrain, robot, 0.0, 0.0, 0.0).A)
    assert np.all(np.diff(costs) > 0), costs
    assert costs[-1] < 1


@pytest.mark.parametrize("name", PRESETS)
@pytest.mark.parametrize("resolution", [0.05, 0.01])
def test_ground_clearance_on_flat_ground_is_the_chassis_underside_height(name, resolution):
    # M_vic are the DEM's points (eq. 1), so a sample between cell centres sees up to
    # resolution / sqrt(2) of horizontal offset: G lies in [h, sqrt(h^2 + res^2 / 2)].
    robot = RobotModel.load(name)
    a = tracktrav.assess(generators.plane(2.2, resolution), robot, 0.0, 0.0, 0.0)
    c = robot.chassis
    h = c.center[2] - c.size[2] / 2 + robot.tracks[0].wheel_radius
    assert h - 1.5e-3 <= a.G <= math.sqrt(h**2 + resolution**2 / 2) + 1e-3
    if resolution == 0.01:
        assert a.G == pytest.approx(h, abs=1.5e-3)


def test_ground_clearance_grows_with_roughness():
    robot = RobotModel.load("talos")
    medians = []
    for roughness in (0.0, 0.03, 0.08):
        terrain = generators.rough(4.0, 0.05, roughness=roughness, correlation_length=0.15, rng=2)
        g = [tracktrav.assess(terrain, robot, x, 0.0, 0.0).G for x in (-0.4, 0.0, 0.4)]
        medians.append(np.median(g))
    assert np.all(np.diff(medians) > 0), medians


def test_flippers_whose_limit_comes_before_the_ground_end_at_their_limit(flat):
    # on flat ground the talos flippers touch at about 5.4 deg (see above); cap them at 3 deg
    robot = RobotModel.load("talos")
    capped = dataclasses.replace(robot, flippers=tuple(
        dataclasses.replace(f, limits=(f.limits[0], math.radians(3.0))) for f in robot.flippers))
    a = tracktrav.assess(flat, capped, 0.0, 0.0, 0.0)
    assert a.flipper_at_limit.all() and not a.flipper_in_contact.any()
    np.testing.assert_allclose(a.flipper_angles, math.radians(3.0))


def test_same_inputs_give_the_same_numbers():
    terrain = generators.rough(3.0, 0.05, roughness=0.05, rng=9)
    robot = RobotModel.load("talos")
    a = tracktrav.assess(terrain, robot, 0.1, 0.2, 0.7).to_dict()
    b = tracktrav.assess(terrain, robot, 0.1, 0.2, 0.7).to_dict()
    a.pop("timings_ms"), b.pop("timings_ms")
    assert a == b


def test_speed_history_records_the_convergence_curve(flat):
    a = tracktrav.assess(flat, RobotModel.load("talos"), 0.0, 0.0, 0.0)
    assert a.speed_history.shape == (a.steps, 2)
    assert (a.speed_history[-3:] < 0.0025).all()
    assert a.speed_history[0, 0] > 0.0025


def test_a_step_cap_gives_converged_false_not_an_exception(flat):
    a = tracktrav.assess(flat, RobotModel.load("talos"), 0.0, 0.0, 0.0, options={"max_steps": 2})
    assert not a.converged and a.steps == 2


def test_paper_options_are_available():
    opts = AssessOptions.paper()
    assert (opts.friction, opts.timestep, opts.linear_tolerance, opts.rest_steps) == (50.0, 0.015, 0.0025, 1)
    a = tracktrav.assess(generators.plane(3.0, 0.05), RobotModel.load("scout"), 0.0, 0.0, 0.0, options=opts)
    assert a.converged


def test_json_has_the_public_keys(flat):
    d = tracktrav.assess(flat, RobotModel.load("talos"), 0.0, 0.0, 0.0).to_dict()
    for key in ("method", "converged", "steps", "pose", "drift", "flippers", "com", "contacts", "support_polygon",
                "tipover_angles_deg", "costs", "timings_ms"):
        assert key in d
    assert set(d["pose"]) == {"x", "y", "z", "roll_deg", "pitch_deg", "yaw_deg"}
    assert set(d["drift"]) == {"dx", "dy", "dyaw_deg"}
    assert set(d["costs"]) == {"G", "O", "A"}
    assert set(d["timings_ms"]) >= {"stabilize", "articulate", "G", "O", "A", "total"}
    assert set(d["flippers"][0]) == {"name", "angle_deg", "in_contact", "at_limit"}


def test_json_is_strict_unknown_values_are_null(flat):
    a = tracktrav.assess(flat, RobotModel.load("talos"), 0.0, 0.0, 0.0)
    d = dataclasses.replace(a, A=float("nan"), tipover_angles=np.array([np.inf])).to_dict()
    text = json.dumps(d, allow_nan=False)
    assert json.loads(text)["costs"]["A"] is None and json.loads(text)["tipover_angles_deg"] == [None]


@pytest.mark.parametrize("x, y, message", [
    (50.0, 0.0, "too near the terrain edge or outside it"),
    (1.2, 0.0, "too near the terrain edge or outside it"),
])
def test_poses_off_the_map_or_near_its_edge(flat, x, y, message):
    with pytest.raises(InputError, match=message):
        tracktrav.assess(flat, RobotModel.load("talos"), x, y, 0.0)


def test_unknown_cells_beyond_the_robots_reach_are_a_void_it_cannot_rest_on(flat):
    robot = RobotModel.load("talos")
    h = flat.heights.copy()
    h[:, :16] = np.nan  # x <= -0.75 m: inside the simulated patch (0.83 m), beyond the reach (0.68 m)
    holey = Terrain(h, 0.05, flat.origin)
    a, b = tracktrav.assess(holey, robot, 0.0, 0.0, 0.0), tracktrav.assess(flat, robot, 0.0, 0.0, 0.0)
    # the void deepens the height field's elevation range, so its float32 heights round differently
    assert a.z == pytest.approx(b.z, abs=1e-4) and a.G == pytest.approx(b.G, abs=1e-4)
    np.testing.assert_allclose(a.flipper_angles, b.flipper_angles, atol=1e-3)


def test_unknown_cells_under_the_robot():
    h = generators.plane(3.0, 0.05).heights.copy()
    h[30, 30] = np.nan
    with pytest.raises(InputError, match=r"unknown terrain: NaN cells within the robot.s reach"):
        tracktrav.assess(Terrain(h, 0.05, (-1.5, -1.5)), RobotModel.load("talos"), 0.0, 0.0, 0.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"yaw": "north"}, "yaw must be a number"),
    ({"method": "magic"}, "method must be one of physics, quasistatic"),
    ({"options": {"timestep": -1}}, "option timestep must be a number > 0"),
    ({"options": {"bounce": 1}}, "unknown option"),
])
def test_bad_arguments(flat, kwargs, message):
    args = dict(x=0.0, y=0.0, yaw=0.0) | kwargs
    with pytest.raises(InputError, match=message):
        tracktrav.assess(flat, RobotModel.load("talos"), args.pop("x"), args.pop("y"), args.pop("yaw"), **args)


def test_divergence_is_a_physics_error_with_the_state(flat, monkeypatch):
    from tracktrav.physics import guards

    real = guards.warning_counts
    calls = {"n": 0}

    def fake(data):
        calls["n"] += 1
        counts = real(data)
        return counts + (calls["n"] > 3)

    monkeypatch.setattr(guards, "warning_counts", fake)
    from tracktrav.physics import settle

    monkeypatch.setattr(settle, "warning_counts", fake)
    with pytest.raises(PhysicsError, match=r"MuJoCo raised .* \(state: x=0.1, y=0, yaw_deg=0\)"):
        tracktrav.assess(flat, RobotModel.load("talos"), 0.1, 0.0, 0.0)


def test_batch_marks_bad_states_invalid_and_completes(flat):
    states = np.array([[0.0, 0.0, 0.0], [9.0, 0.0, 0.0], [0.1, 0.1, 1.0], [np.nan, 0, 0]])
    b = tracktrav.assess_many(flat, RobotModel.load("talos"), states, workers=1)
    assert b.valid.tolist() == [True, False, True, False]
    assert "too near the terrain edge" in b.reason[1] and "not finite" in b.reason[3]
    assert np.isnan(b.z[1]) and b.z[0] == pytest.approx(0.07, abs=2e-3)
    assert b.flipper_angles.shape == (4, 4)


def test_batch_with_worker_processes_matches_in_process(flat):
    states = np.array([[0.0, 0.0, 0.0], [0.1, 0.1, 1.0], [-0.1, 0.05, 2.0]])
    robot = RobotModel.load("scout")
    a = tracktrav.assess_many(flat, robot, states, workers=1)
    b = tracktrav.assess_many(flat, robot, states, workers=2)
    np.testing.assert_array_equal(a.z, b.z)
    np.testing.assert_array_equal(a.flipper_angles, b.flipper_angles)


def test_a_fall_is_judged_against_the_simulated_patch_not_the_whole_dem():
    """The fall test reads the patch the robot was simulated on: a window of a DEM cuts the same
    patch as the DEM, so a tiled map keeps the status even where the DEM's lowest cell is elsewhere."""
    from types import SimpleNamespace

    from tracktrav.physics.state import FALL_DEPTH, _status
    from tracktrav.status import Status

    settled = SimpleNamespace(converged=True, steps=10)
    patch = Terrain(np.full((5, 5), 2.0), 0.05, (0.0, 0.0))  # its lowest cell 2 m, the DEM's may be far lower
    below, above = 2.0 - FALL_DEPTH - 0.01, 2.0 - FALL_DEPTH + 0.01
    assert _status(settled, 0.0, 0.0, below, patch, "")[0] == Status.LEFT_TERRAIN
    assert _status(settled, 0.0, 0.0, above, patch, "") == (Status.REST, "")
