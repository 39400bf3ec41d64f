"""`tracktrav predict --map`: the learnt model over a whole DEM, in the cost-map format, with its band."""

import json
import math
import warnings

import numpy as np
import pytest

from _synthetic import synthetic_assess
from conftest import reason_at
from tracktrav import RobotModel
from tracktrav.cli import main
from tracktrav.learn import OutOfRangeWarning, learn, load_model, predict
from tracktrav.learn.predict_map import band_layer, compare_maps, predict_map
from tracktrav.maps import CostMap
from tracktrav.terrain import generators


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pmap")
    result = learn(RobotModel.load("talos"), folder / "run", 600, evaluator=synthetic_assess, workers=1, figure=False,
                   ceiling_groups=0)
    dem = generators.rough(4.0, 0.05, roughness=0.05, correlation_length=0.2, slope=math.radians(8), aspect=0.7,
                           rng=3)
    dem.save(folder / "dem.npz")
    return result.model, dem, folder


def test_map_cells_hold_what_predict_gives_at_those_states(setup):
    model, dem, _ = setup
    cm = predict_map(model, dem, yaws=6, stride=2)
    assert cm.shape == (41, 41) and cm.n_yaw == 6 and cm.method == "learnt" and cm.robot == "talos"
    half = math.ceil(model.window_half_size / dem.resolution)  # 14 cells: map cells 7 .. 33 fit
    assert cm.fits[7, 7] and cm.fits[33, 33] and not cm.fits[6, 20] and not cm.fits[20, 34]
    assert cm.fits.sum() == (41 - 2 * 7) ** 2 and half == 14
    x, y = cm.xy_grid()
    cells = [(0, 7, 7), (3, 20, 11), (5, 33, 33), (2, 15, 28)]
    k, r, c = (np.array(v) for v in zip(*cells))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OutOfRangeWarning)
        p = predict(model, dem, x[r, c], y[r, c], cm.yaws[k])
    assert p.valid.all() and cm.rest[k, r, c].all()
    for j, t in enumerate(model.targets):
        np.testing.assert_allclose(cm.layers[t][k, r, c], p.mean[:, j], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(cm.layers[band_layer(t, "lo")][k, r, c], p.low[:, j], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(cm.layers[band_layer(t, "hi")][k, r, c], p.high[:, j], rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(cm.layers["in_range"][k, r, c], p.in_range.astype(float))
    assert np.isnan(cm.layers["G"][:, ~cm.fits]).all() and not cm.rest[:, ~cm.fits].any()
    assert np.isnan(cm.layers["roll"]).all()  # the model does not predict the pose
    assert (cm.reason_code[:, ~cm.fits] == 1).all() and (cm.reason_code[cm.rest] == 0).all()


def test_unknown_cells_make_their_states_invalid_with_a_reason(setup):
    model, dem, _ = setup
    heights = dem.heights.copy()
    heights[30:60, 30:60] = np.nan  # 1.5 m of unknown ground: more than half of the windows over it
    holed = type(dem)(heights, dem.resolution, dem.origin)
    cm = predict_map(model, holed, yaws=2, stride=2)
    assert cm.fits[22, 22] and not cm.rest[:, 22, 22].any()
    assert reason_at(cm, 0, 22, 22).startswith("unknown terrain")
    assert np.isnan(cm.layers["A_hi"][:, 22, 22]).all() and np.isnan(cm.layers["in_range"][:, 22, 22]).all()


def test_cli_map_file_is_a_cost_map_with_the_band_and_matches_single_predictions(setup, tmp_path, capsys):
    model, dem, folder = setup
    out = tmp_path / "learnt.npz"
    code, text, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json",
                              "--map", "-o", out, "--yaws", 4, "--stride", 2, "--json")
    assert code == 0, err
    summary = json.loads(text)
    assert summary["states"] == 27 * 27 * 4 and summary["valid"] == 27 * 27 * 4
    cm = CostMap.load(out)
    for name in ("G_lo", "G_hi", "O_lo", "A_hi", "flipper_front_left_lo", "in_range"):
        assert name in cm.layers
    x, y = cm.xy_grid()
    for k, r, c in ((1, 10, 12), (3, 30, 25)):
        code, text, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json",
                                  "--x", repr(float(x[r, c])), "--y", repr(float(y[r, c])),
                                  "--yaw", repr(math.degrees(cm.yaws[k])), "--json")
        assert code == 0, err
        one = json.loads(text)["predictions"]
        assert cm.layers["O"][k, r, c] == pytest.approx(one["O"]["mean"], rel=1e-9)
        assert cm.layers["A_lo"][k, r, c] == pytest.approx(one["A"]["low"], rel=1e-9)
        assert math.degrees(cm.layers["flipper_rear_left_hi"][k, r, c]) == pytest.approx(
            one["flipper_rear_left_deg"]["high"], rel=1e-9)
    # the summaries over yaw are those of `tracktrav map`: worst_A is the largest valid A over the yaws
    np.testing.assert_allclose(cm.summary["worst_A"][cm.fits], cm.layers["A"].max(axis=0)[cm.fits])


def test_compare_counts_the_solver_values_inside_the_learnt_band(setup, tmp_path, capsys):
    model, dem, folder = setup
    learnt = predict_map(model, dem, yaws=2, stride=4)
    layers = {n: v.copy() for n, v in learnt.layers.items()}
    layers["A"] = np.where(np.arange(layers["A"].shape[2]) % 2 == 0, learnt.layers["A"],
                           learnt.layers["A_hi"] + 1.0)  # even columns at the mean, odd ones above the band
    solver = CostMap(yaws=learnt.yaws, resolution=learnt.resolution, origin=learnt.origin, stride=4,
                     method="quasistatic", robot="talos", flipper_names=learnt.flipper_names, layers=layers,
                     rest=learnt.rest, reason_code=learnt.reason_code, reasons=learnt.reasons, fits=learnt.fits)
    result = compare_maps(learnt, solver)
    even = (np.arange(learnt.shape[1]) % 2 == 0)[None, None, :] & learnt.rest
    assert result["A"]["states"] == learnt.rest.sum()
    assert result["A"]["band_coverage"] == pytest.approx(even.sum() / learnt.rest.sum())
    assert result["G"]["r2"] == 1.0 and result["G"]["band_coverage"] == 1.0 and result["O"]["mae"] == 0.0
    solver.save(tmp_path / "solver.npz")
    png = tmp_path / "cmp.png"
    code, text, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json",
                              "--map", "-o", tmp_path / "l.npz", "--yaws", 2, "--stride", 4, "--compare",
                              tmp_path / "solver.npz", "--png", png, "--json")
    pytest.importorskip("matplotlib")
    assert code == 0, err
    got = json.loads(text)["compare"]["targets"]
    assert got["A"]["band_coverage"] == pytest.approx(result["A"]["band_coverage"])
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    ([], "--map needs -o OUT.npz"),
    (["-o", "{tmp}/m.tif"], "cannot write the learnt cost map to"),
    (["-o", "{tmp}/m.npz", "--png", "{tmp}/m.jpg"], "must be a .png file"),
    (["-o", "{tmp}/m.npz", "--robot", "scout"], "this mobility model was trained for robot talos"),
    (["-o", "{tmp}/m.npz", "--yaws", "0"], "yaws (number of headings) must be a whole number >= 1, got 0"),
    (["-o", "{tmp}/m.npz", "--stride", "0"], "stride must be a whole number >= 1, got 0"),
    (["-o", "{tmp}/m.npz", "--stride", "3", "--compare", "{tmp}/solver.npz"],
     "the cost map to compare has 21 x 21 cells of 0.2 m"),
    (["-o", "{tmp}/m.npz", "--stride", "4", "--yaws", "5", "--compare", "{tmp}/solver.npz"],
     "the cost map to compare has 2 yaws, the learnt map 5: use --yaws 2"),
    (["-o", "{tmp}/missing/m.npz"], "does not exist"),
])
def test_predict_map_bad_input_is_one_line_and_writes_nothing(setup, tmp_path, capsys, args, message):
    model, dem, folder = setup
    predict_map(model, dem, yaws=2, stride=4).save(tmp_path / "solver.npz")
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json",
                             "--map", *[a.format(tmp=tmp_path) for a in args])
    assert code == 2 and out == "" and err.count("\n") == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_solver_map_of_another_robot_is_refused(setup, tmp_path, capsys):
    import dataclasses

    model, dem, folder = setup
    dataclasses.replace(predict_map(model, dem, yaws=2, stride=4), robot="scout").save(tmp_path / "scout.npz")
    code, out, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json", "--map",
                             "-o", tmp_path / "m.npz", "--yaws", 2, "--stride", 4, "--compare", tmp_path / "scout.npz")
    assert code == 2 and "the cost map to compare is for robot scout, the model for talos" in err
    assert not (tmp_path / "m.npz").exists()


def test_newer_model_version_is_refused_before_the_map_is_written(setup, tmp_path, capsys):
    _, _, folder = setup
    data = json.loads((folder / "run" / "model.json").read_text())
    data["version"] = 99
    (tmp_path / "newer.json").write_text(json.dumps(data))
    code, out, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", tmp_path / "newer.json", "--map",
                             "-o", tmp_path / "m.npz")
    assert code == 2 and "format version 99, newer than this tracktrav reads" in err and err.count("\n") == 1
    assert not (tmp_path / "m.npz").exists()
    assert load_model(folder / "run" / "model.json").robot_name == "talos"


def test_single_state_options_that_need_map_are_refused(setup, capsys, tmp_path):
    _, _, folder = setup
    code, out, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json",
                             "--x", 0, "--y", 0, "-o", tmp_path / "m.npz")
    assert code == 2 and "-o applies to --map only" in err
    code, out, err = run_cli(capsys, "predict", folder / "dem.npz", "--model", folder / "run" / "model.json")
    assert code == 2 and "give the state with --x and --y" in err
