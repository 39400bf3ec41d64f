"""Cost-map heat maps over the terrain's relief and the arcs picture: what the pictures hold
(the relief under the layer, invalid cells in grey, the yaw arrow) and `tracktrav map-show`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import tracktrav
from tracktrav.cli import main
from tracktrav.maps import candidate_arcs, cost_map
from tracktrav.robot import load_robot
from tracktrav.terrain import generators
from tracktrav.viz.maps import INVALID_RGBA, arcs_png, costmap_png, layer_values


@pytest.fixture(scope="module")
def scene():
    terrain = generators.rough(3.0, 0.05, roughness=0.03, correlation_length=0.3, rng=3)
    robot = load_robot("talos")
    return terrain, robot, cost_map(terrain, robot, yaws=4, stride=3, method="quasistatic")


def _pixels(path) -> np.ndarray:
    with Image.open(path) as png:
        return np.asarray(png.convert("RGB")).astype(int)


def test_heat_map_over_relief_with_grey_invalid_cells(scene, tmp_path):
    terrain, robot, cm = scene
    path = costmap_png(cm, "worst_A", tmp_path / "a.png", terrain=terrain)
    image = _pixels(path)
    grey = np.array(INVALID_RGBA[:3]) * 255
    # the margin where the robot does not fit is invalid: drawn grey (blended over the relief)
    near_grey = (np.abs(image - grey).max(axis=2) < 40) & (np.ptp(image, axis=2) < 12)
    assert near_grey.mean() > 0.02
    # the heat map's magma colours are present
    purple = (image[..., 0] > image[..., 1] + 40) & (image[..., 2] > image[..., 1] + 20)
    assert purple.mean() > 0.05


def test_per_yaw_layer_needs_its_index_and_shows_the_yaw(scene, tmp_path):
    terrain, robot, cm = scene
    with pytest.raises(tracktrav.InputError, match="yaw index"):
        costmap_png(cm, "G", tmp_path / "g.png")
    values, label, yaw = layer_values(cm, "C", 1)
    assert values.shape == cm.shape and yaw == pytest.approx(cm.yaws[1]) and "yaw 90 deg" in label
    values, label, yaw = layer_values(cm, "roll", 2)
    np.testing.assert_allclose(values, np.degrees(cm["roll"][2]), equal_nan=True)
    assert "deg" in label
    with_arrow = _pixels(costmap_png(cm, "C", tmp_path / "c1.png", terrain=terrain, yaw_index=1))
    assert with_arrow.shape[0] > 300
    with pytest.raises(tracktrav.InputError, match="available"):
        layer_values(cm, "nope")


def test_arcs_over_relief(scene, tmp_path):
    terrain, robot, _ = scene
    fan = candidate_arcs(terrain, robot, 0.0, 0.0, 0.0, arcs=5, length=0.6, step=0.15, method="quasistatic")
    image = _pixels(arcs_png(terrain, fan, tmp_path / "fan.png"))
    saturated = np.ptp(image, axis=2) > 120  # turbo-coloured arcs over the grey relief
    assert saturated.sum() > 500


def test_map_show_command(scene, tmp_path, capsys):
    terrain, robot, cm = scene
    cm.save(tmp_path / "m.npz")
    terrain.save(tmp_path / "t.npz")
    out = tmp_path / "show.png"
    assert main(["map-show", str(tmp_path / "m.npz"), "--terrain", str(tmp_path / "t.npz"), "--layer", "A",
                 "--yaw-index", "0", "-o", str(out)]) == 0
    assert out.exists() and "wrote" in capsys.readouterr().out
    assert main(["map-show", str(tmp_path / "m.npz"), "--layer", "A", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "yaw index" in err
    assert main(["map-show", str(tmp_path / "m.npz"), "-o", str(tmp_path / "x.gif")]) == 2
    assert ".png" in capsys.readouterr().err


def test_assess_convergence_option(tmp_path, capsys):
    dem = tmp_path / "plane.npz"
    generators.plane(3.0, 0.05, slope=math.radians(5)).save(dem)
    conv = tmp_path / "conv.png"
    assert main(["assess", str(dem), "--x", "0", "--y", "0", "--convergence", str(conv)]) == 0
    assert conv.exists()
    capsys.readouterr()
