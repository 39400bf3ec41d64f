"""Fig. 9: the held-out samples as points and the model's own calibrated band, per cost, against slope,
roughness and complexity; the picture is drawn from arrays (viz does not import learn)."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from _synthetic import synthetic_assess
from tracktrav import RobotModel
from tracktrav.learn import learn
from tracktrav.learn.dataset import read_dataset
from tracktrav.learn.figure import AXES, bin_band
from tracktrav.learn.basis import FEATURES

pytest.importorskip("matplotlib")

SRC = Path(__file__).resolve().parents[1] / "src" / "tracktrav"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig9") / "run"
    result = learn(RobotModel.load("talos"), out, 600, evaluator=synthetic_assess, workers=1, ceiling_groups=0)
    _, columns = read_dataset(out, limit=600)
    return result, columns


def test_points_are_the_held_out_rows_and_their_band_is_the_models(run):
    result, columns = run
    model, figure = result.model, result.figure
    assert [p.target for p in figure.panels] == ["G", "O", "A"]
    for panel in figure.panels:
        m = model.metrics[panel.target]
        # the rows fit_model held out: as many, and the share inside the band it measured on them
        assert len(panel.rows) == m["n_test"]
        assert abs(panel.coverage - m["band_coverage"]) <= 1.0 / m["n_test"]
        np.testing.assert_array_equal(panel.y, np.asarray(columns[panel.target], float)[panel.rows])
        feats = [np.asarray(columns[k], float)[panel.rows] for k in FEATURES]
        mean, sigma = model.evaluate(*feats)
        low, high = model.band_at(mean, sigma, feats[0], feats[1])
        k = model.targets.index(panel.target)
        np.testing.assert_allclose(panel.low, low[:, k], rtol=0, atol=1e-12)
        np.testing.assert_allclose(panel.high, high[:, k], rtol=0, atol=1e-12)
        np.testing.assert_array_equal(panel.inside, (panel.y >= panel.low) & (panel.y <= panel.high))
        np.testing.assert_allclose(panel.x["slope"], feats[0])
        np.testing.assert_allclose(panel.x["complexity"], feats[0] / model.scales[0] + feats[1] / model.scales[1])
    # none of the held-out rows was among the fitted ones: together with the training rows they make every row
    assert result.model.info["n_test"] + result.model.info["n_train"] == result.model.info["n_valid"]


def test_binned_band_is_the_mean_of_the_samples_bands_per_bin():
    x = np.array([0.05, 0.15, 0.12, 0.95, 1.7])  # 1.7 lies beyond the last edge: it counts in the last bin
    low, mean, high = np.array([1.0, 2, 4, 8, 16]), np.array([2.0, 3, 5, 9, 17]), np.array([3.0, 4, 6, 10, 18])
    b = bin_band(x, low, mean, high, np.linspace(0, 1, 5))
    np.testing.assert_array_equal(b.count, [3, 0, 0, 2])
    np.testing.assert_allclose(b.low[[0, 3]], [7 / 3, 12])
    np.testing.assert_allclose(b.high[[0, 3]], [13 / 3, 14])
    assert np.isnan(b.low[1]) and np.isnan(b.mean[2])
    np.testing.assert_allclose(b.centres, [0.125, 0.375, 0.625, 0.875])


def test_the_drawn_points_and_band_are_the_figures_arrays(run, tmp_path):
    from tracktrav.viz.learn import plot_mobility

    result, _ = run
    figure = result.figure
    path = tmp_path / "fig9.png"
    fig = plot_mobility(figure, None)
    axes = np.asarray(fig.axes).reshape(len(figure.panels), len(AXES))
    for row, panel in zip(axes, figure.panels):
        for ax, axis in zip(row, AXES):
            scale = 180 / math.pi if axis == "slope" else 1.0
            inside, outside, band = ax.collections[:3]
            np.testing.assert_allclose(inside.get_offsets(), np.column_stack(
                [panel.x[axis][panel.inside] * scale, panel.y[panel.inside]]))
            np.testing.assert_allclose(outside.get_offsets(), np.column_stack(
                [panel.x[axis][~panel.inside] * scale, panel.y[~panel.inside]]))
            # in each bin, the band's polygon spans the mean of the samples' own lows and highs
            vertices = np.concatenate([p.vertices for p in band.get_paths()])
            b = panel.binned[axis]
            for k in np.flatnonzero(b.count > 0):
                sel = np.clip(np.searchsorted(b.edges, panel.x[axis], side="right") - 1, 0, len(b.count) - 1) == k
                at = np.isclose(vertices[:, 0], b.centres[k] * scale)
                assert np.isclose(vertices[at, 1].min(), panel.low[sel].mean())
                assert np.isclose(vertices[at, 1].max(), panel.high[sel].mean())
            assert any(line.get_label().startswith("model mean") for line in ax.lines)
    import matplotlib.pyplot as plt

    plt.close(fig)
    plot_mobility(figure, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_arrows_point_down_learn_returns_data_and_viz_draws_it():
    for path in (SRC / "learn").glob("*.py"):
        assert not any("viz" in name for name in _imports(path)), path
    assert not any("learn" in name for name in _imports(SRC / "viz" / "learn.py"))


def test_columns_other_than_the_fitted_ones_are_refused(run):
    from tracktrav import InputError
    from tracktrav.learn.figure import mobility_figure

    result, columns = run
    fewer = {k: v[:500] for k, v in columns.items()}
    with pytest.raises(InputError, match="the model was fitted on 600"):
        mobility_figure(fewer, result.model)
