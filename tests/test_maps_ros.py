"""Cost maps to ROS: the occupancy mapping (analytic), the GridMap + OccupancyGrid bag read back with
rosbags directly, the map server pair, and `tracktrav map --bag/--nav2`."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402

import _maps_fake  # noqa: E402
from _pgm import read_pgm  # noqa: E402
from tracktrav.cli import app, main  # noqa: E402
from tracktrav.errors import InputError  # noqa: E402
from tracktrav.maps import CostMap  # noqa: E402
from tracktrav.maps.ros import (OccupancyMapping, occupancy_from_costmap, write_costmap_bag,  # noqa: E402
                                write_costmap_map_server)
from tracktrav.terrain import generators  # noqa: E402
from tracktrav.terrain.io.ros.types import typestore  # noqa: E402


def small_costmap(a_values, fits=None, yaws=(0.0,)):
    """A cost map whose only non-zero cost is A (so C = A with the default scales); NaN A = invalid."""
    a = np.asarray(a_values, dtype=float)
    rows, cols = a.shape
    n = len(yaws)
    fits = np.ones_like(a, bool) if fits is None else np.asarray(fits, bool)
    valid = np.isfinite(a) & fits
    per = lambda v: np.where(valid, v, np.nan)[None].repeat(n, axis=0)  # noqa: E731
    layers = {"z": per(np.zeros_like(a)), "roll": per(np.zeros_like(a)), "pitch": per(np.zeros_like(a)),
              "G": per(np.zeros_like(a)), "O": per(np.zeros_like(a)), "A": per(a)}
    reason = np.where(fits, np.where(valid, 0, 2), 1).astype(np.int16)[None].repeat(n, axis=0)
    return CostMap(yaws=yaws, resolution=0.25, origin=(1.0, -2.0), stride=1, method="quasistatic", robot="test",
                   flipper_names=(), layers=layers, rest=valid[None].repeat(n, axis=0), reason_code=reason,
                   reasons=("", "the robot does not fit here", "tipped over"), fits=fits)


A_VALUES = [[0.0, 0.5, 0.999, 1.0], [2.0, np.nan, np.nan, 0.3]]
FITS = [[True, True, True, True], [True, True, False, True]]


def test_occupancy_mapping_by_hand():
    cm = small_costmap(A_VALUES, FITS)
    # C = A: 0 -> 0, 0.5 -> 50, 0.999 -> 99, A >= 1 -> lethal; invalid (fits, no valid yaw) -> lethal;
    # not assessed -> unknown; 0.3 -> floor(30) = 30
    np.testing.assert_array_equal(occupancy_from_costmap(cm), [[0, 50, 99, 100], [100, 100, -1, 30]])
    np.testing.assert_array_equal(occupancy_from_costmap(cm, OccupancyMapping(invalid="unknown")),
                                  [[0, 50, 99, 100], [100, -1, -1, 30]])
    np.testing.assert_array_equal(occupancy_from_costmap(cm, OccupancyMapping(layer="worst_A", lethal=0.5)),
                                  [[0, 100, 100, 100], [100, 100, -1, 60]])


@pytest.mark.parametrize("kwargs, message", [
    (dict(layer="best_yaw"), "the occupancy layer must be one of"),
    (dict(lethal=0.0), "the lethal level must be a number > 0"),
    (dict(invalid="free"), "invalid cells must become one of lethal, unknown"),
])
def test_occupancy_mapping_rejects_bad_settings(kwargs, message):
    with pytest.raises(InputError, match=message):
        OccupancyMapping(**kwargs)


def dem_layer(message, name):
    """A GridMap layer (column-major, start 0) in DEM orientation, decoded here by grid_map's layout."""
    nx = round(message.info.length_x / message.info.resolution)
    ny = round(message.info.length_y / message.info.resolution)
    array = message.data[list(message.layers).index(name)]
    assert [(d.label, d.size) for d in array.layout.dim] == [("column_index", ny), ("row_index", nx)]
    m = np.asarray(array.data, dtype=float).reshape(ny, nx).T  # M[i, j] = data[j * nx + i]
    return m[::-1, ::-1].T  # index (0, 0) at +x/+y -> row along +y, column along +x


def read_all(path):
    with AnyReader([path]) as reader:  # our bags carry their definitions: no type store needed
        return {c.topic: (c.msgtype, reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()}


@pytest.mark.parametrize("name", ["cm.bag", "cm.mcap", "cm_folder"])
def test_costmap_bag_holds_every_layer(tmp_path, name):
    cm = small_costmap(A_VALUES, FITS, yaws=(0.0, math.pi / 2))
    path = write_costmap_bag(tmp_path / name, cm, per_yaw=True, frame_id="odom", stamp=2.0)
    got = read_all(path)
    assert set(got) == {"/grid_map", "/map"}
    msgtype, grid = got["/grid_map"]
    assert msgtype == "grid_map_msgs/msg/GridMap"
    assert grid.info.resolution == 0.25 and grid.outer_start_index == 0 and grid.inner_start_index == 0
    # the map centre: origin + size / 2 - resolution / 2 (cell centres from (1, -2), 4 x 2 cells)
    assert (grid.info.pose.position.x, grid.info.pose.position.y) == pytest.approx((1.375, -1.875))
    for summary in ("worst_G", "worst_O", "worst_A", "worst_C", "best_C", "best_yaw", "valid_fraction",
                    "unstable_fraction"):
        np.testing.assert_array_equal(dem_layer(grid, summary), cm[summary].astype(np.float32))
    np.testing.assert_array_equal(dem_layer(grid, "valid"), cm.rest.any(axis=0))
    np.testing.assert_array_equal(dem_layer(grid, "fits"), cm.fits)
    np.testing.assert_array_equal(dem_layer(grid, "A_yaw90"), cm["A"][1].astype(np.float32))
    np.testing.assert_array_equal(dem_layer(grid, "valid_yaw0"), cm.rest[0])
    header = grid.header if hasattr(grid, "header") else grid.info.header
    assert header.frame_id == "odom" and header.stamp.sec == 2
    msgtype, occ = got["/map"]
    assert msgtype == "nav_msgs/msg/OccupancyGrid"
    assert (occ.info.width, occ.info.height) == (4, 2) and occ.info.resolution == 0.25
    assert (occ.info.origin.position.x, occ.info.origin.position.y) == (0.875, -2.125)  # lower-left corner
    np.testing.assert_array_equal(occ.data.reshape(2, 4), [[0, 50, 99, 100], [100, 100, -1, 30]])


def test_map_server_pair_is_what_the_server_reads(tmp_path):
    import yaml

    cm = small_costmap(A_VALUES, FITS)
    yaml_path, pgm_path = write_costmap_map_server(tmp_path / "map.yaml", cm)
    meta = yaml.safe_load(yaml_path.read_text())
    assert meta["image"] == "map.pgm" and meta["mode"] == "raw" and meta["negate"] == 0
    assert meta["resolution"] == 0.25 and meta["origin"] == [0.875, -2.125, 0.0]
    pixels = read_pgm(pgm_path)
    # mode raw: pixel = occupancy, 255 unknown; image row 0 is the top (highest y)
    occupancy = np.where(pixels == 255, -1, pixels.astype(int))[::-1]
    np.testing.assert_array_equal(occupancy, [[0, 50, 99, 100], [100, 100, -1, 30]])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.pgm", "map.yaml"]


# ------------------------------------------------------------------ the CLI
@pytest.fixture(autouse=True)
def maps_commands():
    names = {c.name for c in app.registered_commands}
    if "map" in names:
        yield
        return
    from tracktrav.cli import maps as cli_maps

    before = list(app.registered_commands)
    cli_maps.register(app)
    yield
    app.registered_commands[:] = before


@pytest.fixture
def dem(tmp_path):
    t = generators.plane(3.0, 0.1, slope=math.radians(8), aspect=math.radians(30))
    path = tmp_path / "dem.npz"
    t.save(path)
    return t, path


def test_map_cli_writes_the_bag_and_the_map_server_pair(capsys, monkeypatch, dem, tmp_path):
    _maps_fake.install(monkeypatch)
    terrain, path = dem
    out, bag, nav = tmp_path / "m.npz", tmp_path / "m.bag", tmp_path / "nav.yaml"
    code = main(["map", str(path), "--robot", "talos", "--yaws", "4", "--stride", "2", "-o", str(out), "--no-png",
                 "--no-tif", "--bag", str(bag), "--per-yaw", "--nav2", str(nav), "--frame", "odom"])
    assert code == 0, capsys.readouterr().err
    cm = CostMap.load(out)
    got = read_all(bag)
    _, grid = got["/grid_map"]
    np.testing.assert_array_equal(dem_layer(grid, "elevation"), terrain.heights[::2, ::2].astype(np.float32))
    np.testing.assert_array_equal(dem_layer(grid, "worst_C"), cm["worst_C"].astype(np.float32))
    np.testing.assert_array_equal(dem_layer(grid, "G_yaw270"), cm["G"][3].astype(np.float32))
    assert grid.info.header.frame_id == "odom"  # ROS 1: the header sits in GridMapInfo
    _, occ = got["/map"]
    expected = occupancy_from_costmap(cm, terrain=terrain)
    np.testing.assert_array_equal(occ.data.reshape(cm.shape), expected)
    assert (expected == -1).any() and (expected >= 0).any()  # the edge is unknown, the middle assessed
    pixels = read_pgm(nav.with_suffix(".pgm"))
    np.testing.assert_array_equal(np.where(pixels == 255, -1, pixels.astype(int))[::-1], expected)
    with AnyReader([bag]) as reader:
        assert {c.topic: c.digest for c in reader.connections}["/grid_map"] == "95681e052b1f73bf87b7eb984382b401"


@pytest.mark.parametrize("extra, message", [
    (["--nav2", "map.png"], "--nav2 "),
    (["--nav2-layer", "best_yaw"], "the occupancy layer must be one of"),
    (["--invalid", "free"], "invalid cells must become one of lethal, unknown"),
    (["--bag", "x.bag", "--ros", "2"], "ends in .bag, the ROS 1 format"),
    (["--ros", "1"], "--ros applies to --bag"),
])
def test_map_cli_bad_ros_options_fail_before_the_map(capsys, monkeypatch, dem, tmp_path, extra, message):
    calls = []
    _maps_fake.install(monkeypatch, calls=calls)
    _, path = dem
    monkeypatch.chdir(tmp_path)
    code = main(["map", str(path), "--robot", "talos", "--yaws", "2", "-o", "m.npz", "--no-png", "--no-tif", *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and "\n" not in err
    assert calls == [] and sorted(p.name for p in tmp_path.iterdir()) == ["dem.npz"]


def test_typestore_knows_both_gridmap_layouts():
    # ROS 1 keeps the header in GridMapInfo, ROS 2 in GridMap (grid_map_msgs on master and ros2)
    ros1 = typestore(1).get_msgdef("grid_map_msgs/msg/GridMapInfo").fields
    ros2 = typestore(2).get_msgdef("grid_map_msgs/msg/GridMap").fields
    assert ros1[0][0] == "header" and ros2[0][0] == "header"
