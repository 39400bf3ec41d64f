"""The CI-sized version of bench/validate_quasistatic.py: quasi-static against physics (MuJoCo)
on planes, steps and a rough patch, with the targets of issue 3 (median angle difference
<= 0.5 deg, 95th percentile <= 2 deg, 95th percentile |dz| <= 2 cm)."""

from __future__ import annotations

import numpy as np
import pytest

from tracktrav.pipeline import assess_many
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen


def suite():
    yaws = np.radians([0.0, 60.0, 135.0, -100.0])
    for slope in (0.0, 12.0, 24.0):
        yield gen.plane(3.0, 0.05, slope=np.radians(slope), aspect=0.4), np.column_stack(
            [np.zeros(4), np.zeros(4), yaws])
    # a 0.1 m step, the robot wholly on one side of it, facing it or away (not balanced on its edge)
    xs = np.array([-0.45, -0.3, 0.3, 0.45, -0.45, 0.45])
    yield gen.step(4.0, 0.05, height=0.1), np.column_stack(
        [xs, [0.1, -0.2, 0.0, 0.2, 0.0, -0.1], [0.0, 0.0, np.pi, np.pi, np.pi, 0.0]])
    rng = np.random.default_rng(5)
    yield gen.rough(4.0, 0.05, roughness=0.04, correlation_length=0.3, rng=rng), np.column_stack(
        [rng.uniform(-0.8, 0.8, 12), rng.uniform(-0.8, 0.8, 12), rng.uniform(-np.pi, np.pi, 12)])


@pytest.fixture(scope="module")
def differences():
    robot = RobotModel.load("talos")
    rows = []
    for terrain, states in suite():
        p = assess_many(terrain, robot, states, method="physics", workers=1)
        q = assess_many(terrain, robot, states, method="quasistatic")
        assert p.valid.all() and q.valid.all()
        assert q.converged.all()
        rows.append(np.column_stack([np.degrees(np.abs(p.roll - q.roll)), np.degrees(np.abs(p.pitch - q.pitch)),
                                     np.abs(p.z - q.z), np.abs(p.O - q.O), np.abs(p.G - q.G)]))
    return np.vstack(rows)


def test_angle_targets(differences):
    angles = np.concatenate([differences[:, 0], differences[:, 1]])
    assert np.median(angles) <= 0.5
    assert np.percentile(angles, 95) <= 2.0


def test_height_target(differences):
    assert np.percentile(differences[:, 2], 95) <= 0.02


def test_costs_follow(differences):
    # O follows the angles; G (a max over underside samples, 0.02 m apart) within a centimetre
    assert np.percentile(differences[:, 3], 95) <= 0.005
    assert np.percentile(differences[:, 4], 95) <= 0.01
