"""The noise ceiling: its estimator against analytic cases, its grouped samples, and `learn`'s report."""

import math

import numpy as np
import pytest

from _synthetic import synthetic_assess
from tracktrav import InputError, RobotModel
from tracktrav.learn.ceiling import ceiling_specs, measure_noise_ceiling, noise_ceiling
from tracktrav.learn.patches import FeatureRanges
from tracktrav.learn.samples import SampleTask

RANGES = FeatureRanges(slope=(0.0, 0.4), roughness=(0.0, 0.2))


def test_ceiling_of_a_known_mean_plus_known_noise():
    # cost = f(features) + N(0, s^2): Var(f) of f = 3 slope / 0.4 with slope ~ U(0, 0.4) is 9 / 12 = 0.75,
    # so the ceiling is 1 - s^2 / (0.75 + s^2) = 0.75 / (0.75 + 0.25) = 0.75 for s = 0.5.
    rng = np.random.default_rng(5)
    groups, replicates = 4000, 6
    f = 3 * rng.uniform(0.0, 0.4, groups) / 0.4
    values = f[:, None] + rng.normal(0.0, 0.5, (groups, replicates))
    c = noise_ceiling(values)
    # the jackknife error is ~0.004 here: +/- 0.02 is 5 of them
    assert c["ceiling_se"] < 0.006
    assert c["ceiling"] == pytest.approx(0.75, abs=0.02)
    assert c["within_var"] == pytest.approx(0.25, rel=0.03) and c["total_var"] == pytest.approx(1.0, rel=0.05)
    assert c["groups"] == groups and c["samples"] == groups * replicates


def test_ceiling_limits_and_missing_members():
    rng = np.random.default_rng(6)
    f = rng.normal(size=(200, 1))
    assert noise_ceiling(np.repeat(f, 4, axis=1))["ceiling"] == pytest.approx(1.0)  # no noise at all
    pure = noise_ceiling(rng.normal(size=(2000, 5)))  # no signal: the between part clamps at 0 or near
    assert pure["ceiling"] == pytest.approx(0.0, abs=0.02)
    values = f + rng.normal(0.0, 1.0, (200, 4))
    values[0, 1:] = np.nan  # a group of one is left out; a NaN member elsewhere is skipped
    values[1, 0] = np.nan
    c = noise_ceiling(values)
    assert c["groups"] == 199 and c["samples"] == 199 * 4 - 1
    assert math.isnan(noise_ceiling(np.ones((1, 5)))["ceiling"])
    with pytest.raises(InputError, match="must be a \\(groups, replicates\\) array"):
        noise_ceiling(np.ones(5))


def test_group_members_share_nominal_features_and_differ_in_their_terrain():
    specs = ceiling_specs(RANGES, 3, 4, seed=1)
    assert [s.index for s in specs] == list(range(12))
    for g in range(3):
        members = specs[4 * g:4 * g + 4]
        assert len({(s.slope, s.roughness, s.heading) for s in members}) == 1
        assert len({s.noise_seed for s in members}) == 4 and len({s.aspect for s in members}) == 4
        assert 0.0 <= members[0].slope <= 0.4 and 0.0 <= members[0].roughness <= 0.2
        assert all(0.05 <= s.correlation_length <= 0.30 for s in members)
    assert specs[0].slope != specs[4].slope
    assert ceiling_specs(RANGES, 3, 4, seed=1) == specs
    with pytest.raises(InputError, match="at least 2 groups of at least 2 patches, got 1 groups"):
        ceiling_specs(RANGES, 1, 4)


def test_measured_ceiling_of_the_synthetic_stand_in():
    # The stand-in's costs are closed-form in the *measured* window features, which the random
    # terrain moves away from the nominal ones only a little: G = 0.2 + 2 roughness depends on the
    # nominal roughness almost exactly, so its ceiling is near 1; every target's lies in [0, 1].
    task = SampleTask(robot=RobotModel.load("talos"), evaluator=synthetic_assess)
    out = measure_noise_ceiling(task, RANGES, groups=8, replicates=3, seed=0)
    assert set(out) >= {"G", "O", "A"}
    assert out["G"]["ceiling"] > 0.9 and out["G"]["groups"] == 8
    assert all(0.0 <= v["ceiling"] <= 1.0 for v in out.values())
