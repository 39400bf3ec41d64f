"""Friction that holds (issue 11): the contact modes of the physics scene.

Oracles: the figures of the issue (stairs, state x 0.35, y 0, yaw 20 deg: an independent
rigid-body engine settles it with 2.4 deg of yaw), planes (pitch = -slope) and the MuJoCo model's
own compiled options. The control (the soft elliptic contacts before issue 11 creep to the step
cap there) is a chaotic outcome that flips with the BLAS kernel, so it lives in the bench:
``bench/friction_hold.py --candidates baseline "mode noslip"``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

import tracktrav
from tracktrav import AssessOptions, InputError, RobotModel
from tracktrav.physics import scene as physics_scene
from tracktrav.terrain import generators

from conftest import assert_angle_close


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def issue_stairs():
    # tracktrav terrain make stairs --size 4 --resolution 0.05 --count 5 --start 0.3
    return generators.stairs(4.0, 0.05, count=5, start=0.3)


#: issue 11's contact modes were measured at the friction then the default; at the robot's own 0.75
#: (issue 20) the elliptic contacts let the robot yaw 4.4 deg on these stairs
ISSUE_11_FRICTION = {"friction": 3.0}


def test_stairs_of_the_issue_come_to_rest_within_the_step_cap(issue_stairs, talos):
    a = tracktrav.assess(issue_stairs, talos, 0.35, 0.0, math.radians(20), options=ISSUE_11_FRICTION)
    assert a.converged and a.steps < AssessOptions().max_steps
    # no more yaw creep than the independent engine's 2.4 deg
    assert abs(math.degrees(a.dyaw)) < 2.4
    assert math.hypot(a.dx, a.dy) < 0.01


@pytest.mark.parametrize("mode", ["noslip", "elliptic"])
def test_both_modes_rest_facing_up_a_plane_at_minus_the_slope(talos, mode):
    terrain = generators.plane(3.0, 0.05, slope=math.radians(20), aspect=0.0)
    a = tracktrav.assess(terrain, talos, 0.0, 0.0, 0.0, options={"contact": mode})
    assert a.converged
    assert_angle_close(a.pitch, -math.radians(20), 0.5, "pitch")
    assert_angle_close(a.roll, 0.0, 0.5, "roll")
    assert abs(math.degrees(a.dyaw)) < 0.1 and math.hypot(a.dx, a.dy) < 2e-3


def _compiled(mode, friction):
    scene = physics_scene.get_scene(RobotModel.load("talos"), 31, 0.05, 0.5, 0.015, friction, mode)
    return scene.model.opt


def test_the_modes_compile_to_the_settings_they_name():
    opt = _compiled("noslip", 3.0)
    assert (opt.cone, opt.noslip_iterations) == (mujoco.mjtCone.mjCONE_PYRAMIDAL, 50)
    opt = _compiled("elliptic", 3.0)
    assert (opt.cone, opt.noslip_iterations, opt.impratio) == (mujoco.mjtCone.mjCONE_ELLIPTIC, 0, 3.0)


def test_large_frictions_use_elliptic_cones_where_pyramids_go_soft():
    opt = _compiled("noslip", 50.0)
    assert opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    # and the paper's friction rests on flat ground at the wheel height
    a = tracktrav.assess(generators.plane(3.0, 0.05), RobotModel.load("talos"), 0.0, 0.0, 0.0,
                         options={"friction": 50.0})
    assert a.converged and a.z == pytest.approx(0.07, abs=1.5e-3)


def test_a_scene_compiles_the_contact_settings_it_is_given():
    # other settings than the modes' (bench/friction_hold.py's candidates) go in through `Scene`'s `contact`
    contact = replace(physics_scene.BASELINE_CONTACT, impratio=7.0, noslip_iterations=4)
    opt = physics_scene.Scene(RobotModel.load("talos"), 31, 0.05, 1.0, 0.015, 3.0, contact).model.opt
    assert (opt.cone, opt.impratio, opt.noslip_iterations) == (mujoco.mjtCone.mjCONE_ELLIPTIC, 7.0, 4)


def test_unknown_contact_mode_is_a_one_line_error(talos):
    with pytest.raises(InputError, match="option contact must be one of noslip, elliptic, got 'hard'") as info:
        tracktrav.assess(generators.plane(3.0, 0.05), talos, 0.0, 0.0, 0.0, options={"contact": "hard"})
    assert "\n" not in str(info.value)
    with pytest.raises(InputError, match="unknown contact mode 'hard'"):
        physics_scene.contact_for("hard", 3.0)


def test_option_modes_are_the_scene_modes():
    from tracktrav.options import CONTACT_MODES

    assert tuple(physics_scene.CONTACT_MODES) == CONTACT_MODES


def test_noslip_mode_has_no_warnings_on_a_fine_flat_dem(talos):
    """1 cm cells make the most contacts (the no-slip pass needs the larger arena)."""
    a = tracktrav.assess(generators.plane(2.2, 0.01), talos, 0.0, 0.0, 0.0)
    assert a.converged and np.isfinite(a.z)
