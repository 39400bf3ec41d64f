"""GridMap messages of the real grid_map bags (ANYbotics/grid_map, grid_map_demos/data, BSD-3-Clause).

The oracle of every test is the message itself, decoded here with rosbags and grid_map's own
index arithmetic (grid_map_core's getPositionFromIndex: the centre of buffer index (i, j) is
``position + length / 2 - resolution / 2 - resolution * ((i, j) - start) mod size``, and a
column-major ``Float32MultiArray`` holds ``M[i, j]`` at ``data[j * size_x + i]``), not through
tracktrav's reader.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
from _gridmap_oracle import check_dem_against_message, gridmap_cells, messages_of  # noqa: E402
from tracktrav.cli import main  # noqa: E402
from tracktrav.terrain.io.ros.dems import dem_from_gridmap, read_bag_message  # noqa: E402


@pytest.fixture
def ros1_bag(data_file) -> Path:
    return data_file("gridmap/grid_map.bag")


@pytest.fixture
def ros2_bag(data_file) -> Path:
    return data_file("gridmap/grid_map_bag")


def test_ros1_bag_elevation_matches_its_message(ros1_bag):
    (message,) = messages_of(ros1_bag)
    got = dem_from_gridmap(read_bag_message(ros1_bag, "/grid_map"))
    # what the message says: 1.2 x 3.6 m at 0.03 m centred on (0, 0) in frame "map", 906 known cells
    assert (message.info.length_x, round(message.info.length_y, 9), message.info.resolution) == (1.2, 3.6, 0.03)
    assert got.gridmap.frame_id == "map" and got.source.ros == 1 and got.source.count == 1
    assert got.dem.terrain.shape == (120, 40)
    np.testing.assert_allclose(got.dem.terrain.origin, [-0.6 + 0.015, -1.8 + 0.015], atol=1e-12)
    assert int(np.isfinite(got.dem.terrain.heights).sum()) == 906
    check_dem_against_message(got.dem.terrain, message)
    assert got.source.stamp == pytest.approx(1462890071.571275949, abs=1e-6)


@pytest.mark.parametrize("index", [0, 1, 2, 3])
def test_ros2_bag_every_message_matches(ros2_bag, index):
    messages = messages_of(ros2_bag)
    assert len(messages) == 4
    got = dem_from_gridmap(read_bag_message(ros2_bag, "/grid_map", index=index))
    assert got.source.ros == 2 and got.source.index == index
    check_dem_against_message(got.dem.terrain, messages[index])
    # the colour layer comes along, cell for cell
    assert list(got.gridmap.layers) == ["elevation", "color"] and "color" in got.extra
    x, y, colour, _ = gridmap_cells(messages[index], "color")
    t = got.dem.terrain
    c = np.rint((x - t.origin[0]) / t.resolution).astype(int)
    r = np.rint((y - t.origin[1]) / t.resolution).astype(int)
    np.testing.assert_array_equal(got.extra["color"][r, c], colour)


def test_ros2_stamp_picks_the_nearest_message(ros2_bag):
    # header stamps of the four messages: 1600034996.508386554 (twice), 1600035098.656938846 (twice)
    early = read_bag_message(ros2_bag, "/grid_map", stamp=1600034990.0)
    late = read_bag_message(ros2_bag, "/grid_map", stamp=1600035100.0)
    assert early.index == 0 and early.stamp == pytest.approx(1600034996.508386554, abs=1e-6)
    assert late.index == 2 and late.stamp == pytest.approx(1600035098.656938846, abs=1e-6)
    assert read_bag_message(ros2_bag, "/grid_map").index == 3  # default: the last


def test_cli_import_both_bags(ros1_bag, ros2_bag, tmp_path, capsys):
    for bag, name in ((ros1_bag, "a.npz"), (ros2_bag, "b.npz")):
        out = tmp_path / name
        assert main(["terrain", "import", str(bag), "--topic", "/grid_map", "-o", str(out)]) == 0
        message = messages_of(bag)[-1]
        with np.load(out) as data:
            from tracktrav.terrain import Terrain

            t = Terrain(data["heights"], float(data["resolution"]), data["origin"])
            check_dem_against_message(t, message)
            assert ("color" in data.files) == (bag == ros2_bag)
    stdout = capsys.readouterr().out
    assert "layers elevation, color" in stdout and "120 x 40 cells at 0.03 m" in stdout


def test_cli_show_lists_the_layers(ros2_bag, capsys):
    assert main(["terrain", "show", str(ros2_bag), "--topic", "/grid_map", "--index", "1", "--no-png"]) == 0
    out = capsys.readouterr().out
    assert "message     2 of 4 on /grid_map (ROS 2)" in out
    assert "layers      elevation, color (heights from elevation; basic: elevation)" in out
    assert "120 x 40 cells" in out


def test_real_bag_topic_errors_list_what_is_there(ros2_bag, tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert main(["terrain", "import", str(ros2_bag), "--topic", "/map", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "no topic '/map'; the bag holds: /grid_map (grid_map_msgs/msg/GridMap, 4 msg)" in err
    assert main(["terrain", "import", str(ros2_bag), "--topic", "/grid_map", "--layer", "height", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "no layer 'height'; its layers: elevation, color" in err
    assert not out.exists()


def marv_pointcloud2(cloud, ros: int, stamp_sec: int):
    """The real MARV scan (ctu-vras/monoforce) as the organised PointCloud2 an Ouster driver publishes:
    128 x 1024 points, its own bytes, fields at their structured-array offsets."""
    from tracktrav.terrain.io.ros.types import POINTCLOUD2, typestore

    T = typestore(ros).types
    kinds = {"f4": 7, "u4": 6, "u2": 4}
    fields = [T["sensor_msgs/msg/PointField"](name=name, offset=cloud.dtype.fields[name][1],
                                              datatype=kinds[cloud.dtype.fields[name][0].str[1:]], count=1)
              for name in cloud.dtype.names]
    time = T["builtin_interfaces/msg/Time"](sec=stamp_sec, nanosec=0)
    header = (T["std_msgs/msg/Header"](seq=0, stamp=time, frame_id="os_sensor") if ros == 1
              else T["std_msgs/msg/Header"](stamp=time, frame_id="os_sensor"))
    step = cloud.dtype.itemsize
    return T[POINTCLOUD2](header=header, height=128, width=1024, fields=fields, is_bigendian=False,
                          point_step=step, row_step=step * 1024, data=np.frombuffer(cloud.tobytes(), np.uint8),
                          is_dense=False)


@pytest.mark.parametrize("name, ros", [("scan.bag", 1), ("scan.mcap", 2)])
def test_real_scan_through_a_bag_equals_the_cloud_path(data_file, tmp_path, capsys, name, ros):
    from tracktrav.terrain import Terrain
    from tracktrav.terrain.io.ros.bags import OutMessage, write_bag
    from tracktrav.terrain.io.ros.types import POINTCLOUD2

    scan, calibration = data_file("monoforce/marv_lidar_scan.npz"), data_file("monoforce/marv_calibration.yaml")
    with np.load(scan) as data:
        cloud = data["cloud"]
    # two scans on the topic: the second one (stamp 20 s) is the real one; the first is empty of returns
    empty = cloud.copy()
    empty["x"] = np.nan
    bag = write_bag(tmp_path / name, [OutMessage("/points", POINTCLOUD2, marv_pointcloud2(empty, ros, 10), 10 * 10**9),
                                      OutMessage("/points", POINTCLOUD2, marv_pointcloud2(cloud, ros, 20), 20 * 10**9)])
    options = ["-r", "0.1", "--transform", str(calibration), "--key", "T_base_link__os_sensor",
               "--crop=-8,8,-8,8,-1.5,1.5", "--min-range", "0.7", "--max-hole", "0.3"]
    direct, via_bag = tmp_path / "direct.npz", tmp_path / "bag.npz"
    assert main(["terrain", "import", str(scan), "-o", str(direct), *options]) == 0
    assert main(["terrain", "import", str(bag), "--topic", "/points", "--stamp", "19", "-o", str(via_bag),
                 *options]) == 0, capsys.readouterr().err
    a, b = Terrain.load(direct), Terrain.load(via_bag)
    np.testing.assert_array_equal(a.heights, b.heights)
    np.testing.assert_array_equal(a.origin, b.origin)
    assert np.isfinite(b.heights).sum() > 1000
    # the first message has no return at all: a one-line error, no file
    out = tmp_path / "none.npz"
    assert main(["terrain", "import", str(bag), "--topic", "/points", "--index", "0", "-o", str(out), *options]) == 2
    assert "no point with finite x, y, z" in capsys.readouterr().err and not out.exists()


def test_pointcloud2_pose_comes_from_the_message_stamp(data_file, tmp_path, capsys):
    from tracktrav.terrain import Terrain
    from tracktrav.terrain.io.ros.bags import OutMessage, write_bag
    from tracktrav.terrain.io.ros.types import POINTCLOUD2

    with np.load(data_file("monoforce/marv_lidar_scan.npz")) as data:
        cloud = data["cloud"]
    bag = write_bag(tmp_path / "scan.mcap", [OutMessage("/points", POINTCLOUD2, marv_pointcloud2(cloud, 2, 20), 1)])
    # poses: at 10 s the sensor 1 m up, at 20 s 3 m up; the message is stamped 20 s
    rows = [f"{t}, 1,0,0,0, 0,1,0,0, 0,0,1,{z}" for t, z in ((10.0, 1.0), (20.0, 3.0))]
    (tmp_path / "poses.csv").write_text("stamp,T00,T01,T02,T03,T10,T11,T12,T13,T20,T21,T22,T23\n" + "\n".join(rows))
    common = ["-r", "0.2", "--crop=-5,5,-5,5", "--min-range", "0.7"]
    lifted, plain = tmp_path / "lifted.npz", tmp_path / "plain.npz"
    assert main(["terrain", "import", str(bag), "--topic", "/points", "--poses", str(tmp_path / "poses.csv"),
                 "-o", str(lifted), *common]) == 0, capsys.readouterr().err
    assert main(["terrain", "import", str(bag), "--topic", "/points", "-o", str(plain), *common]) == 0
    a, b = Terrain.load(lifted), Terrain.load(plain)
    known = np.isfinite(a.heights) & np.isfinite(b.heights)
    assert known.sum() > 100
    np.testing.assert_allclose(a.heights[known] - b.heights[known], 3.0, atol=1e-5)


def test_show_draws_a_bag_into_the_current_folder(ros1_bag, tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    before = sorted(p.name for p in ros1_bag.parent.iterdir())
    monkeypatch.chdir(tmp_path)
    assert main(["terrain", "show", str(ros1_bag), "--topic", "/grid_map"]) == 0
    assert "wrote grid_map_grid_map.png" in capsys.readouterr().out
    assert (tmp_path / "grid_map_grid_map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in ros1_bag.parent.iterdir()) == before  # nothing written beside the bag


def test_the_bare_db3_file_reads_like_its_folder(ros2_bag):
    folder = dem_from_gridmap(read_bag_message(ros2_bag, "/grid_map", index=2))
    bare = dem_from_gridmap(read_bag_message(ros2_bag / "grid_map_bag.db3", "/grid_map", index=2))
    np.testing.assert_array_equal(bare.dem.terrain.heights, folder.dem.terrain.heights)
    np.testing.assert_array_equal(bare.extra["color"], folder.extra["color"])
    assert bare.source.stamp == folder.source.stamp
