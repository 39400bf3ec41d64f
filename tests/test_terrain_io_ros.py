"""ROS bags in and out: GridMap conventions, exact round trips, PointCloud2, bad input.

Messages are built and bags read back with rosbags directly; positions come from grid_map's own
formulas (`_gridmap_oracle`), not from tracktrav's reader.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402

from _gridmap_oracle import check_dem_against_message, messages_of  # noqa: E402
from tracktrav.cli import main  # noqa: E402
from tracktrav.errors import InputError  # noqa: E402
from tracktrav.terrain import Terrain  # noqa: E402
from tracktrav.terrain.io.ros.bags import OutMessage, write_bag  # noqa: E402
from tracktrav.terrain.io.ros.dems import dem_from_gridmap, read_bag_message, write_dem_bag  # noqa: E402
from tracktrav.terrain.io.ros.gridmap import layers_from_gridmap  # noqa: E402
from tracktrav.terrain.io.ros.types import GRIDMAP, POINTCLOUD2, typestore  # noqa: E402

T2 = typestore(2).types


def multiarray(matrix, row_major=False, offset=0, pad=0):
    """A Float32MultiArray of grid_map matrix M (n_x, n_y), written by hand."""
    m = np.asarray(matrix, dtype=np.float32)
    outer = m if row_major else m.T  # row-major: outer index i; column-major: outer index j
    inner = outer.shape[1] + pad
    data = np.full(offset + outer.shape[0] * inner, -7.0, np.float32)
    for a in range(outer.shape[0]):
        data[offset + a * inner: offset + a * inner + outer.shape[1]] = outer[a]
    labels = ("row_index", "column_index") if row_major else ("column_index", "row_index")
    dims = [T2["std_msgs/msg/MultiArrayDimension"](label=labels[0], size=outer.shape[0], stride=data.size),
            T2["std_msgs/msg/MultiArrayDimension"](label=labels[1], size=outer.shape[1], stride=inner)]
    return T2["std_msgs/msg/Float32MultiArray"](
        layout=T2["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=offset), data=data)


def gridmap(layers: dict, res=0.1, position=(0.3, -0.2), yaw=0.0, quaternion=None, start=(0, 0), size=None,
            **array_options):
    """A ROS 2 GridMap message of matrices M (n_x, n_y) by layer name."""
    nx, ny = size or next(iter(layers.values())).shape
    q = quaternion or (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    pose = T2["geometry_msgs/msg/Pose"](
        position=T2["geometry_msgs/msg/Point"](x=position[0], y=position[1], z=0.0),
        orientation=T2["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]))
    info = T2["grid_map_msgs/msg/GridMapInfo"](resolution=res, length_x=nx * res, length_y=ny * res, pose=pose)
    header = T2["std_msgs/msg/Header"](stamp=T2["builtin_interfaces/msg/Time"](sec=5, nanosec=250000000),
                                       frame_id="odom")
    return T2[GRIDMAP](header=header, info=info, layers=list(layers), basic_layers=[],
                       data=[multiarray(m, **array_options) for m in layers.values()],
                       outer_start_index=start[0], inner_start_index=start[1])


def random_matrix(nx=5, ny=7, seed=0):
    rng = np.random.default_rng(seed)
    m = rng.uniform(-1, 1, (nx, ny)).astype(np.float32).astype(float)
    m[rng.random((nx, ny)) < 0.2] = np.nan
    return m


def value_at(layers, x, y):
    """The DEM value at world (x, y), by index arithmetic (NaN-safe, exact)."""
    c = (x - layers.origin[0]) / layers.resolution
    r = (y - layers.origin[1]) / layers.resolution
    assert abs(c - round(c)) < 1e-9 and abs(r - round(r)) < 1e-9
    return layers.layers["h"][int(round(r)), int(round(c))]


@pytest.mark.parametrize("start", [(0, 0), (2, 3), (4, 6)])
@pytest.mark.parametrize("options", [{}, {"row_major": True}, {"row_major": True, "offset": 3, "pad": 2},
                                     {"offset": 1, "pad": 1}])
def test_gridmap_layout_and_circular_buffer(start, options):
    m = random_matrix()
    msg = gridmap({"h": m}, start=start, **options)
    got = layers_from_gridmap(msg)
    nx, ny = m.shape
    assert got.shape == (ny, nx) and got.frame_id == "odom" and got.stamp == pytest.approx(5.25)
    for i in range(nx):
        for j in range(ny):
            # grid_map: centre of buffer index (i, j), with the start index unwrapped
            ui, uj = (i - start[0]) % nx, (j - start[1]) % ny
            x = 0.3 + nx * 0.1 / 2 - 0.05 - 0.1 * ui
            y = -0.2 + ny * 0.1 / 2 - 0.05 - 0.1 * uj
            np.testing.assert_equal(value_at(got, x, y), m[i, j])


@pytest.mark.parametrize("quarters", [1, 2, 3, -1])
def test_quarter_turn_pose_is_exact(quarters):
    m = random_matrix(4, 6, seed=quarters + 5)
    yaw = quarters * math.pi / 2
    got = layers_from_gridmap(gridmap({"h": m}, yaw=yaw))
    nx, ny = m.shape
    assert not got.resampled
    assert got.shape == ((ny, nx) if quarters % 2 == 0 else (nx, ny))
    for i in range(nx):
        for j in range(ny):
            lx, ly = nx * 0.1 / 2 - 0.05 - 0.1 * i, ny * 0.1 / 2 - 0.05 - 0.1 * j
            x = 0.3 + math.cos(yaw) * lx - math.sin(yaw) * ly
            y = -0.2 + math.sin(yaw) * lx + math.cos(yaw) * ly
            np.testing.assert_equal(value_at(got, x, y), m[i, j])


def test_other_yaw_is_resampled_to_the_nearest_cell():
    m = random_matrix(6, 8, seed=3)
    m[np.isnan(m)] = 0.5
    yaw = math.radians(30)
    got = layers_from_gridmap(gridmap({"h": m}, yaw=yaw, position=(0.0, 0.0)))
    assert got.resampled
    h = got.layers["h"]
    rows, cols = h.shape
    xs = got.origin[0] + 0.1 * np.arange(cols)
    ys = got.origin[1] + 0.1 * np.arange(rows)
    nx, ny = m.shape
    for r in range(rows):
        for c in range(cols):
            # the frame point back in the map's axes, then grid_map's cell containing it
            lx = math.cos(yaw) * xs[c] + math.sin(yaw) * ys[r]
            ly = -math.sin(yaw) * xs[c] + math.cos(yaw) * ys[r]
            i = math.floor((nx * 0.1 / 2 - lx) / 0.1)
            j = math.floor((ny * 0.1 / 2 - ly) / 0.1)
            if 0 <= i < nx and 0 <= j < ny:
                assert h[r, c] == m[i, j]
            else:
                assert np.isnan(h[r, c])
    assert np.isfinite(h).sum() == pytest.approx(nx * ny, rel=0.1)  # the same area, within a cell's rim


@pytest.mark.parametrize("build, message", [
    (lambda: gridmap({"h": random_matrix()}, quaternion=(math.sin(0.1), 0.0, 0.0, math.cos(0.1))), "is tilted"),
    (lambda: gridmap({"h": random_matrix()}, size=(5, 8)), "holds 5 x 7 cells but the map is 5 x 8"),
    (lambda: gridmap({"h": random_matrix(), "v": random_matrix(5, 6)}, size=(5, 7)), "layer 'v' holds 5 x 6"),
    (lambda: gridmap({"h": random_matrix()}, start=(5, 0)), "start index (5, 0) lies outside its size 5 x 7"),
])
def test_inconsistent_gridmaps_are_input_errors(build, message):
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        layers_from_gridmap(build())


def test_layer_and_data_counts_must_agree():
    msg = gridmap({"h": random_matrix()})
    msg.layers.append("extra")
    with pytest.raises(InputError, match=r"names 2 layers \(h, extra\) but carries 1 data arrays"):
        layers_from_gridmap(msg)


def test_bad_layout_labels_are_input_errors():
    msg = gridmap({"h": random_matrix()})
    msg.data[0].layout.dim[0].label = "x"
    with pytest.raises(InputError, match="layout labels"):
        layers_from_gridmap(msg)


# ------------------------------------------------------------------ round trips
def dem_with_nans(seed=1, rows=9, cols=13):
    rng = np.random.default_rng(seed)
    h = rng.normal(0.0, 0.3, (rows, cols)).astype(np.float32).astype(float)  # float32-exact heights
    h[rng.random((rows, cols)) < 0.15] = np.nan
    return Terrain(h, 0.07, (-1.234, 5.678))


@pytest.mark.parametrize("name, ros", [("dem.bag", 1), ("dem.mcap", 2), ("dem_ros2", 2)])
def test_dem_bag_dem_is_exact(tmp_path, name, ros):
    t = dem_with_nans()
    counts = np.where(np.isfinite(t.heights), 3, 0)
    variance = np.arange(t.heights.size, dtype=float).reshape(t.shape) / 8
    path = write_dem_bag(tmp_path / name, t, {"counts": counts, "variance": variance}, frame_id="odom", stamp=7.5)
    assert path == tmp_path / name
    got = dem_from_gridmap(read_bag_message(path, "/grid_map"))
    back = got.dem.terrain
    assert got.source.ros == ros and got.gridmap.frame_id == "odom" and got.source.stamp == 7.5
    np.testing.assert_array_equal(back.heights, t.heights)  # NaNs in the same places too
    assert back.resolution == t.resolution
    np.testing.assert_allclose(back.origin, t.origin, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got.dem.counts, counts)
    np.testing.assert_array_equal(got.extra["variance"], variance)
    # and by grid_map's own formulas, read with rosbags directly
    (message,) = messages_of(path)
    check_dem_against_message(back, message)
    assert list(message.layers) == ["elevation", "counts", "variance"] and list(message.basic_layers) == ["elevation"]


def test_float64_heights_come_back_as_their_float32_values(tmp_path):
    t = Terrain(np.linspace(0, 1, 12).reshape(3, 4) / 3, 0.1, (0.0, 0.0))
    back = dem_from_gridmap(read_bag_message(write_dem_bag(tmp_path / "x.bag", t), "/grid_map")).dem.terrain
    np.testing.assert_array_equal(back.heights, t.heights.astype(np.float32))  # GridMap layers are float32


def test_cli_export_then_import_is_exact(tmp_path, capsys):
    t = dem_with_nans(seed=4)
    src = tmp_path / "dem.npz"
    t.save(src)
    bag = tmp_path / "dem.bag"
    assert main(["terrain", "export", str(src), "--bag", str(bag), "--frame", "odom", "--stamp", "3"]) == 0
    assert "wrote" in capsys.readouterr().out
    out = tmp_path / "back.npz"
    assert main(["terrain", "import", str(bag), "--topic", "/grid_map", "-o", str(out)]) == 0
    back = Terrain.load(out)
    np.testing.assert_array_equal(back.heights, t.heights)
    np.testing.assert_allclose(back.origin, t.origin, rtol=0, atol=1e-12)
    assert back.resolution == t.resolution
    with AnyReader([bag]) as reader:  # a ROS 1 bag carries its own definitions
        (conn,) = reader.connections
        assert conn.msgtype == GRIDMAP and conn.digest == "95681e052b1f73bf87b7eb984382b401"  # grid_map's md5sum


# ------------------------------------------------------------------ PointCloud2
def pointcloud2(points, *, big_endian=False, datatype=7, pad=4, height=1, frame="lidar", ros=2):
    """A PointCloud2 with x, y, z (+ intensity) and ``pad`` bytes of padding per point, built by hand."""
    T = typestore(ros).types
    points = np.asarray(points, dtype=float)
    kind = {7: "f4", 8: "f8"}[datatype]
    size = np.dtype(kind).itemsize
    order = ">" if big_endian else "<"
    dtype = np.dtype({"names": ["x", "y", "z", "intensity"], "formats": [order + kind] * 3 + [order + "f4"],
                      "offsets": [0, size, 2 * size, 3 * size], "itemsize": 3 * size + 4 + pad})
    rec = np.zeros(len(points), dtype)
    rec["x"], rec["y"], rec["z"] = points.T
    rec["intensity"] = 1.0
    PF = T["sensor_msgs/msg/PointField"]
    fields = [PF(name=n, offset=k * size, datatype=datatype, count=1) for k, n in enumerate("xyz")]
    fields.append(PF(name="intensity", offset=3 * size, datatype=7, count=1))
    width = len(points) // height
    stamp = T["builtin_interfaces/msg/Time"](sec=1, nanosec=0)
    header = (T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame) if ros == 1
              else T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame))
    return T[POINTCLOUD2](header=header, height=height, width=width, fields=fields, is_bigendian=big_endian,
                           point_step=dtype.itemsize, row_step=dtype.itemsize * width,
                           data=np.frombuffer(rec.tobytes(), np.uint8), is_dense=False)


def cloud_points():
    """One point in each cell of a 0.1 m grid (0.01 m off its centre) on the plane z = 0.2 + 0.1 x - 0.05 y;
    some NaN."""
    xs, ys = np.meshgrid(0.01 + 0.1 * np.arange(8), 0.01 + 0.1 * np.arange(6))
    pts = np.column_stack([xs.ravel(), ys.ravel(), 0.2 + 0.1 * xs.ravel() - 0.05 * ys.ravel()])
    pts[[3, 17, 30]] = np.nan  # no return
    return pts


@pytest.mark.parametrize("name, options", [("cloud.bag", {"ros": 1}), ("cloud.mcap", {"big_endian": True}),
                                           ("cloud", {"datatype": 8, "height": 3})])
def test_pointcloud2_bag_to_dem(tmp_path, capsys, name, options):
    pts = cloud_points()
    bag = write_bag(tmp_path / name, [OutMessage("/points", POINTCLOUD2, pointcloud2(pts, **options), 10**9)])
    out = tmp_path / "dem.npz"
    assert main(["terrain", "import", str(bag), "--topic", "/points", "-r", "0.1", "--statistic", "mean",
                 "-o", str(out)]) == 0, capsys.readouterr().err
    t = Terrain.load(out)
    finite = pts[np.isfinite(pts).all(axis=1)]
    assert np.isfinite(t.heights).sum() == len(finite) == 45
    tol = 1e-6 if options.get("datatype") != 8 else 1e-12  # float32 fields round the coordinates
    for x, y, z in finite:
        c = int(np.rint((x - t.origin[0]) / 0.1))
        r = int(np.rint((y - t.origin[1]) / 0.1))
        assert t.heights[r, c] == pytest.approx(z, abs=tol)


def test_pointcloud2_transform_applies(tmp_path, capsys):
    pts = cloud_points()
    bag = write_bag(tmp_path / "cloud.mcap", [OutMessage("/points", POINTCLOUD2, pointcloud2(pts), 10**9)])
    out = tmp_path / "dem.npz"
    lift = "1,0,0,0, 0,1,0,0, 0,0,1,0.5"  # the sensor 0.5 m above the terrain frame
    assert main(["terrain", "import", str(bag), "--topic", "/points", "-r", "0.1", "--statistic", "mean",
                 "--transform", lift, "-o", str(out)]) == 0, capsys.readouterr().err
    t = Terrain.load(out)
    finite = pts[np.isfinite(pts).all(axis=1)]
    assert np.nanmax(t.heights) == pytest.approx(finite[:, 2].max() + 0.5, abs=1e-6)
    assert np.nanmin(t.heights) == pytest.approx(finite[:, 2].min() + 0.5, abs=1e-6)


# ------------------------------------------------------------------ bad input
@pytest.fixture
def mixed_bag(tmp_path):
    """A ROS 2 bag with a GridMap whose layer is one cell short and a PointCloud2."""
    bad = gridmap({"h": random_matrix()})
    bad.data[0].layout.dim[0].size = 6  # column-major: 6 columns of 5 where the map has 7
    bad.data[0].data = bad.data[0].data[:30]
    return write_bag(tmp_path / "mixed", [OutMessage("/bad_map", GRIDMAP, bad, 1),
                                          OutMessage("/points", POINTCLOUD2, pointcloud2(cloud_points()), 1)])


def one_line_error(capsys, *args):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("tracktrav: error: ") and "\n" not in err, err
    return err


def test_bad_bags_are_one_line_errors_without_output(tmp_path, capsys, mixed_bag):
    out = tmp_path / "dem.npz"
    not_bag = tmp_path / "fake.bag"
    not_bag.write_text("hello")
    folder = tmp_path / "folder"
    folder.mkdir()
    cases = [
        ((tmp_path / "missing.bag", "--topic", "/x"), "bag " + str(tmp_path / "missing.bag") + " does not exist"),
        ((not_bag, "--topic", "/x"), "is not a ROS 1 bag"),
        ((mixed_bag, "--topic", "/x"), "no topic '/x'; the bag holds: /bad_map (grid_map_msgs/msg/GridMap, 1 msg), "
                                       "/points (sensor_msgs/msg/PointCloud2, 1 msg)"),
        ((mixed_bag, "--topic", "/bad_map"), "layer 'h' holds 5 x 6 cells but the map is 5 x 7"),
        ((mixed_bag, "--topic", "/points", "--layer", "elevation"), "--layer applies to GridMap messages"),
        ((mixed_bag, "--topic", "/points", "--index", "3"), "--index must be in [-1, 0], got 3"),
    ]
    for args, message in cases:
        err = one_line_error(capsys, "terrain", "import", *args, "-o", out)
        assert message in err
        assert not out.exists()
    err = one_line_error(capsys, "terrain", "show", mixed_bag, "--topic", "/points", "--no-png")
    assert "topic /points holds sensor_msgs/msg/PointCloud2 messages, not grid_map_msgs/msg/GridMap" in err


def test_bad_export_targets(tmp_path, capsys):
    t = dem_with_nans()
    src = tmp_path / "dem.npz"
    t.save(src)
    existing = tmp_path / "ros2"
    existing.mkdir()
    for bag, extra, message in [
        (existing, [], "a ROS 2 bag folder is not overwritten"),
        (tmp_path / "x.bag", ["--ros", "2"], "ends in .bag, the ROS 1 format"),
        (tmp_path / "x.mcap", ["--ros", "1"], "a ROS 1 bag is a file ending in .bag"),
        (tmp_path / "nofolder" / "x.bag", [], "output folder"),
    ]:
        err = one_line_error(capsys, "terrain", "export", src, "--bag", bag, *extra)
        assert message in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dem.npz", "ros2"]  # nothing half-written


def test_write_failure_leaves_nothing(tmp_path):
    t = dem_with_nans()
    with pytest.raises(InputError, match="cannot write the bag"):
        write_bag(tmp_path / "x.bag", [OutMessage("/grid_map", GRIDMAP, object(), 0)])
    assert list(tmp_path.iterdir()) == []
    assert write_dem_bag(tmp_path / "y.bag", t).exists()


def test_a_topic_of_another_type_is_refused(tmp_path, capsys):
    from tracktrav.terrain.io.ros.occupancy import occupancy_message
    from tracktrav.terrain.io.ros.types import OCCUPANCY_GRID

    grid = occupancy_message(typestore(2), 2, [[0, 100], [-1, 50]], 0.1, (0.0, 0.0))
    bag = write_bag(tmp_path / "cm.mcap", [OutMessage("/map", OCCUPANCY_GRID, grid, 0)])
    out = tmp_path / "x.npz"
    err = one_line_error(capsys, "terrain", "import", bag, "--topic", "/map", "-o", out)
    assert ("topic /map holds nav_msgs/msg/OccupancyGrid messages; expected grid_map_msgs/msg/GridMap or "
            "sensor_msgs/msg/PointCloud2") in err
    assert not out.exists()


def test_show_lists_the_extra_layers_of_a_npz(tmp_path, capsys):
    t = dem_with_nans()
    bag = write_dem_bag(tmp_path / "x.bag", t, {"variance": np.ones(t.shape)})
    out = tmp_path / "x.npz"
    assert main(["terrain", "import", str(bag), "--topic", "/grid_map", "-o", str(out)]) == 0
    assert main(["terrain", "show", str(out), "--no-png"]) == 0
    assert "layers      heights, counts, filled, variance" in capsys.readouterr().out


def test_missing_rosbags_names_the_extra(tmp_path, capsys, monkeypatch):
    import sys

    bag = write_dem_bag(tmp_path / "x.bag", dem_with_nans())
    monkeypatch.setitem(sys.modules, "rosbags", None)  # makes `import rosbags` fail
    err = one_line_error(capsys, "terrain", "import", bag, "--topic", "/grid_map", "-o", tmp_path / "y.npz")
    assert "pip install 'tracktrav[io]'" in err
    assert not (tmp_path / "y.npz").exists()


def test_pose_z_lifts_the_height_layer_only():
    m = random_matrix()
    msg = gridmap({"h": m, "v": m})
    msg.info.pose.position.z = 0.5
    got = layers_from_gridmap(msg)
    np.testing.assert_array_equal(got.terrain("h").heights, got.layers["h"] + 0.5)
    np.testing.assert_array_equal(got.layers["v"], got.layers["h"])  # the layers themselves stay as sent
