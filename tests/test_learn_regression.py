"""Mobility regression, model files and prediction on DEMs.

The oracles are outside the library: scikit-learn's polynomial features and least squares, and the
closed form of the synthetic stand-in written out here (`plane_costs`)."""

import json
import math
import os

import numpy as np
import pytest

from _synthetic import synthetic_assess
from tracktrav import InputError, RobotModel, Terrain
from tracktrav.learn import OutOfRangeWarning, learn, load_model, predict
from tracktrav.learn.patches import FeatureRanges
from tracktrav.learn.predict import predict_features
from tracktrav.learn.basis import (FEATURES, INPUTS, complexity, design, model_inputs, monomial_powers, n_terms,
                                   plane_features)
from tracktrav.learn.fit import _ridge, fit_model, split_indices
from tracktrav.learn.model import MobilityModel
from tracktrav.learn.window import WindowMeasurer
from tracktrav.terrain import generators


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def trained(talos, tmp_path_factory):
    out = tmp_path_factory.mktemp("learn") / "run"
    result = learn(talos, out, 600, evaluator=synthetic_assess, workers=1, figure=False)
    return result, out


def sklearn_design(x: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """The design matrix by scikit-learn's `PolynomialFeatures`, its columns in ``powers``' order."""
    from sklearn.preprocessing import PolynomialFeatures

    poly = PolynomialFeatures(int(powers.sum(axis=1).max())).fit(x)
    column = {tuple(row): k for k, row in enumerate(poly.powers_)}
    return poly.transform(x)[:, [column[tuple(row)] for row in powers]]


def plane_costs(slope, heading):
    """The synthetic stand-in's costs on a plane (roughness 0): the base pitches by the slope along
    its heading and rolls by the slope across it; G = 0.2 m, O = (|roll| + |pitch|) / pi,
    A = 1 - cos(slope)."""
    t = np.tan(slope)
    pitch, roll = -np.arctan(t * np.cos(heading)), -np.arctan(t * np.sin(heading))
    return {"G": np.full(np.shape(heading), 0.2), "O": (np.abs(roll) + np.abs(pitch)) / math.pi,
            "A": np.full(np.shape(heading), 1.0 - math.cos(slope))}


def test_monomials_are_graded_so_lower_degrees_are_a_prefix():
    pytest.importorskip("sklearn")
    p = monomial_powers(10, 3)
    assert len(p) == n_terms(10, 3) == 286 and n_terms(17, 2) == 171
    assert (p.sum(axis=1)[:-1] <= p.sum(axis=1)[1:]).all()
    assert len(np.unique(p, axis=0)) == len(p)
    x = np.random.default_rng(0).normal(size=(5, 10))
    X = design(x, p)
    np.testing.assert_allclose(X, np.prod(x[:, None, :] ** p[None], axis=2), rtol=1e-12)
    np.testing.assert_allclose(X, sklearn_design(x, p), rtol=1e-12)  # every monomial, once (a KeyError if not)


def test_the_least_squares_is_scikit_learns():
    """The fit's tiny ridge (1e-8 of the mean diagonal) moves a well-posed least squares by far less
    than the tolerance: the coefficients are scikit-learn's `LinearRegression`'s."""
    sklearn = pytest.importorskip("sklearn.linear_model")
    rng = np.random.default_rng(4)
    x = rng.uniform(-1, 1, (400, len(INPUTS)))
    X = sklearn_design(x, monomial_powers(len(INPUTS), 2))
    y = X @ rng.normal(size=X.shape[1]) + rng.normal(0, 0.1, len(X))
    reference = sklearn.LinearRegression(fit_intercept=False).fit(X, y).coef_
    np.testing.assert_allclose(_ridge(X, y), reference, rtol=0, atol=1e-5 * np.abs(reference).max())


def feature_columns(rng, n):
    slope, rough, heading = rng.uniform(0, 0.4, n), rng.uniform(0, 0.2, n), rng.uniform(-np.pi, np.pi, n)
    inner = (slope + rng.normal(0, 0.05, n)).clip(0), (rough * rng.uniform(0.5, 1.0, n)), heading + rng.normal(0, .2, n)
    cols = plane_features(slope, rough, heading)
    cols.update(slope_inner=inner[0], roughness_inner=inner[1], heading_inner=inner[2],
                env_twist=rng.normal(0, 0.05, n), env_bulge=rng.normal(0, 0.02, n), valid=np.ones(n, bool))
    cols["env_pitch"] = cols["env_pitch"] + rng.normal(0, 0.05, n)
    return cols


def test_fit_recovers_an_exact_polynomial_and_its_trend(talos):
    rng = np.random.default_rng(1)
    n = 500
    cols = feature_columns(rng, n)
    x = model_inputs(*(cols[k] for k in FEATURES), (0.4, 0.2))
    # >= 0.1 everywhere: G cannot be negative, and the model clips it to G >= 0
    target = 0.5 + x[:, 0] ** 2 - 0.5 * x[:, 1] * x[:, 8] + 0.2 * x[:, 4] + 0.1 * x[:, 5] + x[:, 10] * x[:, 16]
    cplx = complexity(cols["slope"], cols["roughness"], (0.4, 0.2))
    cols.update(G=target, O=0.1 + 0.5 * cplx - 0.1 * cplx**3, A=target.copy())
    cols["A"][:5] = np.nan  # missing values of one target are left out of its fit only
    m = fit_model(cols, robot_name="talos", robot_hash="h", method="physics",
                  ranges=FeatureRanges(slope=(0, 0.4), roughness=(0, 0.2)), window_half_size=0.68,
                  envelope=(0.4, 0.25, 0.1), seed=0)
    assert m.metrics["G"]["r2"] == pytest.approx(1.0, abs=1e-9)
    assert m.metrics["G"]["mae"] < 1e-5
    assert m.metrics["O"]["trend_r2"] == pytest.approx(1.0, abs=1e-9)
    assert m.metrics["A"]["n_train"] + m.metrics["A"]["n_test"] == n - 5
    assert "tipped" not in m.targets and m.inner_half_size == pytest.approx(0.35 * 0.68)
    assert m.envelope == (0.4, 0.25, 0.1)
    mean, sigma = m.evaluate(*(cols[k][:10] for k in FEATURES))
    np.testing.assert_allclose(mean[:, 0], target[:10], atol=1e-5)  # the tiny ridge biases ~1e-6
    for k, name in enumerate(m.targets):  # the spread is floored (a zero band would claim certainty)
        assert m.band[name]["sigma_floor"] > 0 and (sigma[:, k] >= m.band[name]["sigma_floor"]).all()


def test_tipped_samples_are_left_out_of_the_costs_and_modelled_as_a_rate():
    rng = np.random.default_rng(2)
    n = 400
    cols = feature_columns(rng, n)
    tipped = cols["slope"] > 0.3
    cols.update(G=np.where(tipped, 50.0, 0.1 + cols["roughness"]), roll=np.where(tipped, 3.0, 0.1),
                pitch=np.zeros(n), dx=np.zeros(n), dy=np.zeros(n))
    cols["dx"][:3] = 2.0  # slid off the patch
    m = fit_model(cols, robot_name="r", robot_hash="h", method="physics", ranges=FeatureRanges(slope=(0, 0.4)),
                  window_half_size=0.68, envelope=(0.4, 0.25, 0.1))
    assert m.info["n_tipped"] == int(tipped.sum()) + int((~tipped[:3]).sum())
    assert m.metrics["G"]["r2"] > 0.999  # the 50 m outliers are not in the fit
    assert "tipped" in m.targets and m.metrics["tipped"]["r2"] > 0.3  # a quadratic fit of a step
    mean, _, _ = predict_features(m, 0.39, 0.1, 0.0)
    assert 0.5 < mean[0, m.targets.index("tipped")] <= 1.0


def test_split_is_seeded_and_disjoint():
    a, b = split_indices(100, 0.2, 3)
    assert len(b) == 20 and len(np.intersect1d(a, b)) == 0 and len(np.union1d(a, b)) == 100
    np.testing.assert_array_equal(b, split_indices(100, 0.2, 3)[1])
    with pytest.raises(InputError, match=r"test_fraction must be in \(0, 1\), got 1.5"):
        split_indices(10, 1.5, 0)


def test_fit_needs_enough_valid_samples_and_the_feature_columns():
    cols = feature_columns(np.random.default_rng(0), 10)
    cols["G"] = np.zeros(10)
    with pytest.raises(InputError, match="need at least 20 valid samples to fit a mobility model, got 10"):
        fit_model(cols, robot_name="r", robot_hash="h", method="physics", ranges=FeatureRanges(),
                  window_half_size=0.5, envelope=(0.4, 0.25, 0.1))
    del cols["slope_inner"], cols["heading_inner"]
    with pytest.raises(InputError, match="dataset lacks the feature column.s. slope_inner, heading_inner"):
        fit_model(cols, robot_name="r", robot_hash="h", method="physics", ranges=FeatureRanges(),
                  window_half_size=0.5, envelope=(0.4, 0.25, 0.1))


def test_learn_writes_model_summary_and_timings(trained):
    result, out = trained
    assert {p.name for p in out.iterdir()} >= {"manifest.json", "data", "model.json", "summary.json", "timings.md"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["samples"] == 600 and summary["valid"] == 600
    assert set(summary["accuracy"]) == {"G", "O", "A", "flipper_front_left", "flipper_front_right",
                                        "flipper_rear_left", "flipper_rear_right"}
    for name in ("G", "O", "A"):
        assert summary["accuracy"][name]["r2"] > 0.999
        assert summary["accuracy"][name]["n_test"] == 120
    assert summary["timings_ms"]["stabilize"]["paper_ms"] == 5.0
    assert summary["timings_ms"]["A"]["paper_ms"] == 0.0008
    assert summary["machine"]["cpu_count"] == os.cpu_count()
    assert "| Stabilisation |" in (out / "timings.md").read_text()


def test_prediction_on_a_dem_matches_the_closed_form(trained, talos):
    result, out = trained
    model = load_model(out / "model.json", talos)
    slope, aspect = math.radians(15), math.radians(40)
    terrain = generators.plane(5.0, 0.05, slope=slope, aspect=aspect)
    yaw = aspect + np.array([0.0, 0.7, -2.0, math.pi / 2])
    p = predict(model, terrain, [0.0, 0.5, -0.5, 1.0], [0.0, -0.5, 0.3, 1.0], yaw)
    expected = plane_costs(slope, yaw - aspect)
    for name in ("G", "O", "A"):
        np.testing.assert_allclose(p[name], expected[name], atol=2e-3)
    assert p.mean.shape == p.spread.shape == (4, 7) and p.valid.all() and p.in_range.all()
    low, high = p.band("O")
    assert (low <= p["O"]).all() and (p["O"] <= high).all()
    d = p.to_dicts()[1]
    assert d["features"]["slope_deg"] == pytest.approx(15.0, abs=1e-6)
    assert d["features"]["heading_deg"] == pytest.approx(math.degrees(0.7), abs=1e-6)
    assert set(d["predictions"]) >= {"G", "O", "A", "flipper_front_left_deg"}
    with pytest.raises(InputError, match="unknown target 'Z'; this model predicts G, O, A"):
        p.band("Z")


def test_saved_model_predicts_exactly_like_the_fitted_one(trained):
    result, out = trained
    model = load_model(out / "model.json")
    rng = np.random.default_rng(2)
    f = [rng.uniform(0, 0.4, 50), rng.uniform(0, 0.2, 50), rng.uniform(-3, 3, 50)] * 2 + [
        rng.normal(0, 0.2, 50) for _ in range(4)]
    a = result.model.evaluate(*f)
    b = model.evaluate(*f)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert model.metrics == json.loads((out / "model.json").read_text())["metrics"]


def test_batched_prediction_reuses_the_measurer(trained):
    result, _ = trained
    terrain = generators.rough(8.0, 0.05, roughness=0.05, slope=0.1, rng=3)
    m = WindowMeasurer(terrain, result.model.window_half_size)
    rng = np.random.default_rng(4)
    x, y, yaw = rng.uniform(-3, 3, 1000), rng.uniform(-3, 3, 1000), rng.uniform(-3, 3, 1000)
    p = predict(result.model, terrain, x, y, yaw, measurer=m)
    q = predict(result.model, terrain, x[:3], y[:3], yaw[:3])
    np.testing.assert_allclose(p.mean[:3], q.mean, rtol=1e-12)
    with pytest.raises(InputError, match="measurer was built for another terrain"):
        predict(result.model, generators.plane(8.0, 0.05), x, y, yaw, measurer=m)


def test_outside_the_training_ranges_warns(trained):
    model = trained[0].model
    terrain = generators.plane(5.0, 0.05, slope=math.radians(40))
    with pytest.warns(OutOfRangeWarning, match="1 of 1 states have terrain features outside the model's training"):
        p = predict(model, terrain, 0.0, 0.0, 0.0)
    assert not p.in_range[0] and p.valid[0]
    with pytest.warns(OutOfRangeWarning, match="roughness"):
        predict_features(model, [0.1, 0.1], [0.05, 0.5], [0.0, 0.0])


def test_a_state_off_the_terrain_is_invalid_not_an_error(trained):
    p = predict(trained[0].model, generators.plane(3.0, 0.05), [0.0, 1.4], [0.0, 0.0], 0.0)
    np.testing.assert_array_equal(p.valid, [True, False])
    assert np.isnan(p.mean[1]).all()


def test_model_of_another_robot_or_version_is_refused(trained, tmp_path):
    out = trained[1]
    scout = RobotModel.load("scout")
    with pytest.raises(InputError) as err:
        load_model(out / "model.json", scout)
    assert "trained for robot talos" in str(err.value) and "not scout" in str(err.value)
    data = json.loads((out / "model.json").read_text())
    data["version"] = 99
    (tmp_path / "v.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"of format version 99, newer than this tracktrav reads \(2\): upgrade"):
        load_model(tmp_path / "v.json")
    data["version"] = 1  # the format before calibrated bands
    (tmp_path / "v1.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="is a mobility model of version 1; this tracktrav reads version 2"):
        load_model(tmp_path / "v1.json")
    (tmp_path / "other.json").write_text(json.dumps({"format_name": "something"}))
    with pytest.raises(InputError, match="is not a tracktrav mobility model"):
        load_model(tmp_path / "other.json")
    (tmp_path / "bad.json").write_bytes(b"\x80\x04pickle")
    with pytest.raises(InputError, match="is not JSON"):
        load_model(tmp_path / "bad.json")
    del data["coef"]
    data["version"] = 2
    (tmp_path / "damaged.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="is a damaged mobility model"):
        load_model(tmp_path / "damaged.json")
    with pytest.raises(InputError, match="does not exist"):
        load_model(tmp_path / "missing.json")
    with pytest.raises(InputError, match="model must be a MobilityModel"):
        predict({"x": 1}, generators.plane(3.0, 0.05), 0, 0, 0)


def test_model_inputs_are_the_plane_gradient_in_the_robot_frame():
    x = model_inputs([0.2, 0.2], [0.1, 0.1], [0.5, -0.5], [0.1, 0.1], [0.05, 0.05], [0.0, 0.0],
                     [0.1, 0.1], [-0.2, 0.2], [0.0, 0.0], [0.02, 0.02], (0.4, 0.2))
    assert x.shape == (2, len(INPUTS)) == (2, 17)
    t = math.tan(0.2) / math.tan(0.4)
    np.testing.assert_allclose(x[0, :5], [t * math.cos(0.5), t * math.sin(0.5), t * math.cos(0.5),
                                          t * math.sin(0.5), 0.5])
    np.testing.assert_allclose(x[1, [0, 2, 3, 4]], x[0, [0, 2, 3, 4]])
    assert x[1, 1] == -x[0, 1]
    np.testing.assert_allclose(x[:, 9], 0.25)
    np.testing.assert_allclose(x[:, [11, 14]], [[-0.2 / math.tan(0.4), 0.2 / math.tan(0.4)],
                                                [0.2 / math.tan(0.4), 0.2 / math.tan(0.4)]])
    np.testing.assert_allclose(x[:, 16], 0.1)


def test_plane_features_match_the_measured_envelope_of_a_plane():
    slope, aspect = math.radians(12), 0.4
    terrain = generators.plane(4.0, 0.05, slope=slope, aspect=aspect)
    yaw = np.array([0.0, 1.0, 2.5, -2.0])
    env = WindowMeasurer(terrain, 0.68).envelope(np.zeros(4), np.zeros(4), yaw, 0.4, 0.25, 0.1)
    ref = plane_features(slope, 0.0, yaw - aspect)
    np.testing.assert_allclose(env.pitch, ref["env_pitch"], atol=1e-12)
    np.testing.assert_allclose(env.roll, ref["env_roll"], atol=1e-12)
    np.testing.assert_allclose(env.twist, 0.0, atol=1e-12)
    np.testing.assert_allclose(env.bulge, 0.0, atol=1e-12)
    off = WindowMeasurer(terrain, 0.68).envelope([1.9], [0.0], [0.0], 0.4, 0.25, 0.1)
    assert not off.valid[0] and np.isnan(off.pitch[0])
    with pytest.raises(InputError, match="unknown feature.s. slope_outer; known: slope, roughness"):
        predict_features(None, 0.1, 0.1, 0.0, slope_outer=0.1)


def test_mobility_model_json_round_trip_keeps_everything(trained):
    m = trained[0].model
    back = MobilityModel.from_dict(json.loads(json.dumps(m.to_dict())))
    assert back.targets == m.targets and back.robot_hash == m.robot_hash
    assert back.trained["slope"] == pytest.approx(m.trained["slope"])
    assert back.scales == pytest.approx(m.scales)


def test_terrain_with_unknown_cells_still_predicts(trained):
    t = generators.plane(4.0, 0.05, slope=0.1)
    h = t.heights.copy()
    h[::3, ::2] = np.nan
    p = predict(trained[0].model, Terrain(h, 0.05, t.origin), 0.0, 0.0, 0.0)
    assert p.valid[0] and p.features.slope[0] == pytest.approx(0.1, abs=1e-9)


def test_the_fused_kernel_is_the_design_matrix_model_with_its_clips_and_band(trained):
    """`MobilityModel.predict_all` (one numba pass, no design matrix) against the plain formulas:
    design(model_inputs) @ coefficients, clipped to the limits, sigma floored, the band per cell."""
    result, _ = trained
    model = result.model
    rng = np.random.default_rng(5)
    n = 1000
    f = [rng.uniform(-0.1, 0.6, n), rng.uniform(-0.02, 0.3, n), rng.uniform(-4, 4, n)] * 2 + [
        rng.normal(0, 0.3, n) for _ in range(4)]
    f[0][:3] = np.nan  # an unmeasured window: NaN everywhere
    mean, sigma, low, high = model.predict_all(*f)
    X = sklearn_design(np.nan_to_num(model_inputs(*f, model.scales)), model.powers)
    X[:3] = np.nan  # the unmeasured windows
    for k, name in enumerate(model.targets):
        lo, hi = model.limits[name]
        ref_mean = np.clip(X[:, :len(model.coef[name])] @ model.coef[name], lo, hi)
        floor = model.band[name]["sigma_floor"]
        ref_sigma = np.maximum(math.sqrt(math.pi / 2) * (X[:, :len(model.spread_coef[name])] @ model.spread_coef[name]),
                               floor)
        np.testing.assert_allclose(mean[:, k], ref_mean, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(sigma[:, k], ref_sigma, rtol=1e-11, atol=1e-12)
        assert np.isnan(mean[:3, k]).all() and np.isnan(high[:3, k]).all()
    ref_low, ref_high = model.band_at(mean, sigma, f[0], f[1])
    np.testing.assert_allclose(low, ref_low, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(high, ref_high, rtol=1e-12, atol=1e-14)
    e_mean, e_sigma = model.evaluate(*f)
    np.testing.assert_array_equal(e_mean, mean)
    with pytest.raises(InputError, match="takes the 10 features"):
        model.predict_all(*f[:3])


@pytest.mark.parametrize("k", [1, 2, 5])
def test_envelope_box_maximum_is_scipys_maximum_filter_with_unknown_cells_left_out(k):
    from scipy import ndimage

    from tracktrav.learn.window import _box_max

    h = np.random.default_rng(k).random((50, 61))
    h[3:9, 4:30] = np.nan
    h[38:, 49:] = np.nan  # a corner block wider than the box: NaN stays NaN there
    filled = np.where(np.isfinite(h), h, -np.inf)
    ref = ndimage.maximum_filter(filled, size=2 * k + 1, mode="nearest")
    ref = np.where(np.isfinite(ref), ref, np.nan)
    np.testing.assert_array_equal(_box_max(h, k), ref)
    assert np.isnan(ref[-1, -1])
