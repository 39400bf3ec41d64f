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
def ros1_bag(shared_data) -> Path:
    return shared_data / "gridmap" / "grid_map.bag"


@pytest.fixture
def ros2_bag(shared_data) -> Path:
    return shared_data / "gridmap" / "grid_map_bag"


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
