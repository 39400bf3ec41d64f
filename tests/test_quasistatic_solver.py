"""Quasi-static stabiliser: analytic oracles on planes, Algorithm 2 on flat ground, non-penetration
checked with the robot's own kinematics (`body_poses`, not the solver's), batch == single, fused
costs == the costs layer's, invalid states and bad input."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tracktrav.costs import angle_stability, ground_clearance, orientation_cost
from tracktrav.errors import InputError
from tracktrav.options import AssessOptions
from tracktrav.pipeline import assess, assess_many
from tracktrav.quasistatic import stable_state, stable_states
from tracktrav.geometry.flippers import GRAZE
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.geometry import body_poses
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.terrain.dem import Terrain
from tracktrav.transforms import matrix_from_rpy, rot_z


def assess_one(terrain, robot, x, y, yaw, options=None):
    return assess(terrain, robot, x, y, yaw, method="quasistatic", options=options)


def assess_batch(terrain, robot, states, options=None):
    return assess_many(terrain, robot, states, method="quasistatic", options=options)


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


def plane_pose(slope, aspect, yaw):
    """(roll, pitch) of a body lying flat on a plane of ``slope`` rising toward ``aspect``."""
    n = np.array([-np.tan(slope) * np.cos(aspect), -np.tan(slope) * np.sin(aspect), 1.0])
    n_local = rot_z(-yaw) @ (n / np.linalg.norm(n))
    return np.arcsin(-n_local[1]), np.arctan2(n_local[0], n_local[2])


def min_gap(terrain, robot, a) -> tuple[float, float]:
    """Smallest vertical gaps (chassis and tracks, flippers) over the terrain of the robot's
    contact samples and flipper hull corners, placed with `body_poses` (not the solver's kinematics)."""
    arrays = compile_robot(robot).arrays
    poses = body_poses(robot, a.bogie_angles, a.flipper_angles)
    R = matrix_from_rpy(a.roll, a.pitch, a.yaw)
    names = ["chassis"] + [t.name for t in robot.bogie_tracks]
    n_base = len(arrays.pts) - len(arrays.flip_verts)
    base = []
    for root, name in zip(range(-1, len(names) - 1), names):
        Rb, pb = poses[name]
        pts = arrays.pts[:n_base][arrays.pts_root[:n_base] == root]
        base.append((pts @ Rb.T + pb) @ R.T + (a.x, a.y, a.z))
    flips = []
    for k, f in enumerate(robot.flippers):
        Rb, pb = poses[f.name]
        pts = arrays.flip_verts[arrays.flip_vidx[k]:arrays.flip_vidx[k + 1]]
        flips.append((pts @ Rb.T + pb) @ R.T + (a.x, a.y, a.z))

    def gap(world):
        world = np.vstack(world)
        return float(np.min(world[:, 2] - terrain.height_at(world[:, 0], world[:, 1])))

    return gap(base), gap(flips)


@pytest.mark.parametrize("slope_deg, yaw_deg", [(0, 0), (10, 0), (20, 0), (15, 90), (25, 45), (12, -150)])
def test_plane_pose_is_analytic(talos, slope_deg, yaw_deg):
    slope, yaw = np.radians(slope_deg), np.radians(yaw_deg)
    terrain = gen.plane(4.0, 0.05, slope=slope)
    a = assess_one(terrain, talos, 0.0, 0.0, yaw)
    roll, pitch = plane_pose(slope, 0.0, yaw)
    # the track bottoms (0.07 m below the base frame) lie on the plane
    assert a.z == pytest.approx(0.07 / np.cos(slope), abs=2e-4)
    assert np.degrees(a.roll) == pytest.approx(np.degrees(roll), abs=0.02)
    assert np.degrees(a.pitch) == pytest.approx(np.degrees(pitch), abs=0.02)
    np.testing.assert_allclose(a.bogie_angles, 0.0, atol=1e-4)
    assert a.converged and a.steps >= 1
    assert (a.method, a.drift_modelled, a.dx, a.dy, a.dyaw) == ("quasistatic", False, 0.0, 0.0, 0.0)
    assert a.O == pytest.approx(orientation_cost(a.roll, a.pitch, 0.0, (1, 1, 1)), abs=1e-12)


def test_facing_up_a_slope_gives_negative_pitch(talos):
    a = assess_one(gen.plane(4.0, 0.05, slope=np.radians(20)), talos, 0.0, 0.0, 0.0)
    assert np.degrees(a.pitch) == pytest.approx(-20.0, abs=0.02)


def test_flat_ground_flippers_touch_at_the_tangent_angle(talos):
    a = assess_one(gen.plane(4.0, 0.05), talos, 0.0, 0.0, 0.0)
    f = talos.flippers[0]
    # the hull's tip wheel is a 16-gon (the MuJoCo hull) with a corner straight below its centre at
    # alpha = 0; turned by alpha it sits L sin(alpha) + r_tip cos(alpha) below the axle, and comes
    # within GRAZE (the grazing rule) of the ground 0.07 m below:
    # alpha = asin((0.07 - GRAZE) / hypot(L, r)) - atan2(r, L)
    expected = np.arcsin((0.07 - GRAZE) / np.hypot(f.length, f.radius_tip)) - np.arctan2(f.radius_tip, f.length)
    np.testing.assert_allclose(a.flipper_angles, expected, atol=1e-6)
    assert a.flipper_in_contact.all() and not a.flipper_at_limit.any()
    # costs come from the costs layer on this state's contacts and centre of mass
    stab = angle_stability(a.contacts, a.com)
    assert a.A == pytest.approx(stab.A, abs=1e-12)
    np.testing.assert_allclose(a.support_polygon, stab.polygon)
    # the whole robot's centre of mass: flippers moved down with their tips
    assert a.com[2] < 0.07 + 0.04
    assert abs(a.com[0]) < 1e-9 and abs(a.com[1]) < 1e-9


def test_paper_steps_without_bisection(talos):
    a = assess_one(gen.plane(4.0, 0.05), talos, 0.0, 0.0, 0.0, AssessOptions(flipper_tolerance=None))
    f = talos.flippers[0]
    # the first Delta-alpha step that collides: start + 18 * 2 deg = 6 deg (contact at 5.38 deg)
    np.testing.assert_allclose(np.degrees(a.flipper_angles), np.degrees(f.start) + 18 * 2.0, atol=1e-9)


def test_flippers_stop_at_their_limit_before_contact(talos):
    # limits below the flat-ground contact angle (5.38 deg): Algorithm 2 stops at the limit
    flippers = tuple(replace(f, limits=(f.limits[0], np.radians(3.0))) for f in talos.flippers)
    robot = replace(talos, flippers=flippers)
    a = assess_one(gen.plane(4.0, 0.05), robot, 0.0, 0.0, 0.0)
    assert a.flipper_at_limit.all() and not a.flipper_in_contact.any()
    np.testing.assert_allclose(a.flipper_angles, np.radians(3.0))


@pytest.mark.parametrize("kind, params, state", [
    ("step", dict(height=0.15, position=0.4), (0.0, 0.0, 0.0)),
    ("stairs", dict(start=0.0), (0.3, 0.0, 0.0)),
    ("rough", dict(roughness=0.06, correlation_length=0.2, rng=7), (0.2, -0.1, 0.7)),
    ("rough", dict(roughness=0.12, correlation_length=0.4, rng=8), (-0.3, 0.2, 2.1)),
])
def test_rest_pose_touches_without_penetrating(talos, kind, params, state):
    terrain = gen.make(kind, size=4.0, resolution=0.05, **params)
    a = assess_one(terrain, talos, *state)
    assert a.converged
    base, flippers = min_gap(terrain, talos, a)
    # the pose touches the ground: a sample, or a DEM vertex against a track, the chassis or a flipper
    fx = (a.contacts[:, 0] - terrain.origin[0]) / terrain.resolution
    fy = (a.contacts[:, 1] - terrain.origin[1]) / terrain.resolution
    on_vertex = (np.abs(fx - np.round(fx)) < 1e-9) & (np.abs(fy - np.round(fy)) < 1e-9)
    assert min(base, flippers) <= 1e-4 or on_vertex.any()
    assert base >= -1e-9  # chassis and tracks never penetrate
    # a flipper in contact stops at its first contact: exact up to the bracketing (1e-7 rad)
    assert flippers >= -1e-6
    assert len(a.contacts) >= 3
    assert a.bogie_angles[0] == pytest.approx(-a.bogie_angles[1])  # the differential
    lo, hi = talos.tracks[0].bogie.limits
    assert lo - 1e-12 <= a.bogie_angles[0] <= hi + 1e-12


def test_rigid_tracks_robot(talos):
    scout = RobotModel.load("scout")
    a = assess_one(gen.plane(4.0, 0.05, slope=np.radians(10)), scout, 0.0, 0.0, 0.0)
    assert a.bogie_angles.shape == (0,)
    assert a.z == pytest.approx(0.08 / np.cos(np.radians(10)), abs=2e-4)
    assert np.degrees(a.pitch) == pytest.approx(-10, abs=0.02)


def test_batch_matches_single_and_is_deterministic(talos):
    terrain = gen.rough(4.0, 0.05, roughness=0.05, correlation_length=0.25, rng=3)
    rng = np.random.default_rng(11)
    states = np.column_stack([rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 12), rng.uniform(-np.pi, np.pi, 12)])
    b1 = assess_batch(terrain, talos, states)
    b2 = assess_batch(terrain, talos, states[::-1])
    assert b1.valid.all() and b1.method == "quasistatic" and not b1.drift_modelled
    for i in range(12):
        a = assess_one(terrain, talos, *states[i])
        for name in ("z", "roll", "pitch", "G", "O", "A"):
            assert abs(getattr(b1, name)[i] - getattr(a, name)) <= 1e-9, name
        np.testing.assert_array_equal(b1.flipper_angles[i], a.flipper_angles)
        np.testing.assert_array_equal(b1.com[i], a.com)
        np.testing.assert_array_equal(b1.contacts[i], a.contacts)
        assert b1.status[i] == a.status
    np.testing.assert_array_equal(b1.z, b2.z[::-1])
    np.testing.assert_array_equal(b1.A, b2.A[::-1])
    np.testing.assert_array_equal(b1.dx, 0.0)


def test_fused_costs_equal_the_costs_layer(talos):
    """The kernel's own G, O, A against the costs layer on the same stable state."""
    terrain = gen.rough(4.0, 0.05, roughness=0.08, correlation_length=0.3, rng=9)
    rng = np.random.default_rng(4)
    for x, y, yaw in zip(rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6), rng.uniform(-np.pi, np.pi, 6)):
        b = stable_states(terrain, talos, [(x, y, yaw)])
        state = b.row(0)
        assert b.fused_costs and b.G[0] == pytest.approx(ground_clearance(state.underside, terrain), abs=1e-12)
        assert b.O[0] == pytest.approx(float(orientation_cost(state.roll, state.pitch, 0.0)), abs=1e-12)
        assert b.A[0] == pytest.approx(angle_stability(state.contacts, state.com).A, abs=1e-12)


def test_the_old_single_state_entry_and_seconds_warn_and_still_answer(talos):
    """`stable_state` and `QuasiStaticBatch.seconds` are deprecated aliases for one release."""
    terrain = gen.plane(4.0, 0.05)
    with pytest.warns(DeprecationWarning, match="stable_states"):
        state, fused = stable_state(terrain, talos, 0.1, 0.0, 0.2)
    b = stable_states(terrain, talos, [(0.1, 0.0, 0.2)])
    assert state.z == b.z[0] and fused["A"] == b.A[0] and state.status == b.status[0]
    with pytest.warns(DeprecationWarning, match="milliseconds"):
        seconds = b.seconds
    assert seconds == pytest.approx(b.timings["stabilize"].sum() / 1e3)


def test_invalid_states_are_flagged_not_raised(talos):
    t = gen.plane(4.0, 0.05)
    h = t.heights.copy()
    h[30:34, 50:54] = np.nan  # a hole near (0.5, -0.5)
    terrain = Terrain(h, 0.05, t.origin)
    states = [(0.0, 1.0, 0.0), (1.9, 0.0, 0.0), (0.5, -0.5, 0.3), (np.nan, 0.0, 0.0), (30.0, 30.0, 0.0)]
    b = assess_batch(terrain, talos, states)
    assert b.valid.tolist() == [True, False, False, False, False]
    assert b.reason[0] == "" and b.status == ["rest", "invalid", "invalid", "invalid", "invalid"]
    assert "off map" in b.reason[1] and "off map" in b.reason[4]
    assert "NaN cells" in b.reason[2]
    assert "non-finite" in b.reason[3]
    assert np.isnan(b.z[1:]).all() and np.isnan(b.flipper_angles[1:]).all()
    assert not b.converged[1:].any() and not b.flipper_in_contact[1:].any()
    assert len(b.contacts[0]) >= 3 and all(len(c) == 0 for c in b.contacts[1:])


def test_keep_contacts_false_and_empty_batch(talos):
    terrain = gen.plane(4.0, 0.05)
    b = stable_states(terrain, talos, [(0.0, 0.0, 0.0)], keep_contacts=False)
    assert b.contacts is None and np.isfinite(b.A[0]) and b.status == ["rest"]
    empty = assess_batch(terrain, talos, np.zeros((0, 3)))
    assert len(empty) == 0


def test_a_robot_that_turns_over_is_named(talos):
    # across an 80 deg slope the rest pose would be 80 deg of roll: past the 75 deg limit
    terrain = gen.plane(4.0, 0.05, slope=np.radians(80.0))
    a = assess_one(terrain, talos, 0.0, 0.0, np.pi / 2)
    assert a.status == "tipped_over" and "tipped over" in a.reason
    assert a.to_dict()["status"] == "tipped_over"


@pytest.mark.parametrize("call, message", [
    (lambda t, r: stable_states("terrain.npz", r, [(0, 0, 0)]), "terrain must be a tracktrav Terrain, got str"),
    (lambda t, r: stable_states(t, "talos", [(0, 0, 0)]), "robot must be a tracktrav RobotModel, got str"),
    (lambda t, r: stable_states(t, r, [(0, 0, 0)], options=[1]), "options must be an AssessOptions or a dict of its fields, got list"),
    (lambda t, r: stable_states(t, r, [(0, 0, 0)], options={"x": 1}), "unknown option(s) x; known:"),
    (lambda t, r: stable_states(t, r, [(float("nan"), 0, 0)], strict=True), "cannot be assessed: non-finite state"),
    (lambda t, r: stable_states(t, r, [(0, "a", 0)]), "states must"),
    (lambda t, r: stable_states(t, r, [(1.9, 0, 0)], strict=True), "cannot be assessed: off map"),
    (lambda t, r: stable_states(t, r, np.zeros((4, 2))), "states must have shape (N, 3) of (x, y, yaw), got shape (4, 2)"),
])
def test_bad_input_messages(talos, call, message):
    terrain = gen.plane(4.0, 0.05)
    with pytest.raises(InputError) as err:
        call(terrain, talos)
    assert message in str(err.value)


@pytest.mark.parametrize("method", ["quasistatic", "physics"])
def test_a_yaw_that_holds_no_angle_is_refused(talos, method):
    terrain = gen.plane(4.0, 0.05)
    b = assess_many(terrain, talos, [(0.0, 0.0, 1e308), (0.0, 0.0, 0.0)], method=method, workers=1)
    assert b.valid.tolist() == [False, True] and "|yaw| at most 1e6 rad" in b.reason[0]
    with pytest.raises(InputError, match=r"yaw must be within \+/-1e\+06 rad"):
        assess(terrain, talos, 0.0, 0.0, 1e308, method=method)


@pytest.mark.parametrize("method", ["quasistatic", "physics"])
def test_perturbed_starts_measure_how_well_defined_a_rest_is(talos, method):
    plane = gen.plane(4.0, 0.05, slope=np.radians(10))
    a = assess(plane, talos, 0.0, 0.0, 0.3, method=method, options={"perturb": 2})
    assert 0.0 <= a.spread < np.radians(0.1)  # a plane has one rest, wherever the robot is put down
    assert a.to_dict()["spread_deg"] == pytest.approx(np.degrees(a.spread))
    assert np.isnan(assess(plane, talos, 0.0, 0.0, 0.3, method=method).spread)
    with pytest.raises(InputError, match=r"option perturb must be an integer in \[0, 16\]"):
        assess(plane, talos, 0.0, 0.0, 0.3, method=method, options={"perturb": -1})


def test_the_spread_is_the_largest_difference_of_the_changed_starts(talos):
    terrain = gen.rough(4.0, 0.05, roughness=0.12, correlation_length=0.2, rng=21)
    a = assess(terrain, talos, 0.3, -0.2, 1.1, method="quasistatic", options={"perturb": 2})
    poses = [(a.roll, a.pitch)] + [
        (b.roll, b.pitch) for b in (assess(terrain, talos, 0.3, -0.2, 1.1, method="quasistatic",
                                           options={"overlay_roll": float(r)}) for r in np.radians([0.3, -0.3]))]
    p = np.array(poses)
    assert a.spread == pytest.approx(np.abs(p[:, None] - p[None]).max(), abs=1e-12)
