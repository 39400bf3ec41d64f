"""The ROS 2 node over real DDS: the node in its own process, a real rclpy client in this one.

One node serves the whole module (its start-up and the planner's warm-up are paid once); the tests
run in file order on its state: the first map, a plan, a 1 m move, bad inputs, parameters. The
window is 3 m at 0.2 m x 8 yaws (1,800 states) to keep the suite lean; bench/bench_ros2.py runs
the issue's 8 m x 16 yaws.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from tracktrav.ros2.env import available

_why_not = available()
pytestmark = pytest.mark.skipif(_why_not is not None, reason=f"ROS 2 extra not installed: {_why_not}")

import _ros2_helpers as H  # noqa: E402 - after the skip: it is harmless, but only useful with rclpy

WINDOW = 3.0
YAWS = 8
STRIDE = 2
RES = 0.1
TERRAIN = "tracktrav: terrain"
MAP = "tracktrav: cost map"
PLAN = "tracktrav: planner"


def step_and_stairs():
    """Stairs up along +x from x = 1 m and a 0.1 m step down across y = -2 m, 10 x 10 m at 0.1 m,
    with an unobserved 1 m square around (3.5, 3.5) (a goal there is on unknown terrain) and a
    2.6 m square plateau 1.5 m high around (-3.5, -3.5) (a goal on it cannot be reached: its search
    runs until the whole lattice is explored)."""
    from tracktrav.terrain import Terrain
    from tracktrav.terrain import generators as g

    stairs = g.make("stairs", size=10.0, resolution=RES, start=1.0)
    step = g.make("step", size=10.0, resolution=RES, height=-0.1, position=-2.0, direction=math.pi / 2)
    h = stairs.heights + step.heights
    x, y = H._xy(stairs)
    h[(np.abs(x - 3.5) < 0.5) & (np.abs(y - 3.5) < 0.5)] = np.nan
    h[(np.abs(x + 3.5) < 1.3) & (np.abs(y + 3.5) < 1.3)] += 1.5
    return Terrain(h, RES, stairs.origin)


@pytest.fixture(scope="module")
def ros(tmp_path_factory):
    """The running node, the client, and the first cost map (pose (0, 0, 0), one cloud)."""
    d = tmp_path_factory.mktemp("ros2")
    domain = H.domain_id()
    params = H.write_params(d / "params.yaml", {"window_size": WINDOW, "yaws": YAWS, "stride": STRIDE,
                                                 "resolution": RES, "record_dir": str(d / "record"),
                                                 "marker_waypoints": 3, "points_reliability": "reliable"})
    node = H.NodeProcess(params, d / "node.log", domain)
    client = None
    try:
        node.wait_log("tracktrav ready", 120)
        client = H.Client(domain)
        client.wait_subscribers()
        terrain = step_and_stairs()
        client.pub_pose.publish(client.pose(0.0, 0.0, 0.0))
        client.pub_points.publish(H.pointcloud2(H.dem_points(terrain), "map", client.stamp()))
        first = client.wait_new("/tracktrav/costmap", 0, 120, "the first cost map")
        yield {"node": node, "client": client, "dir": d, "record": d / "record", "terrain": terrain,
               "first": first, "pose": (0.0, 0.0)}
    finally:
        if client is not None:
            client.close()
        status = node.stop()
    assert status == 143, f"the node did not shut down on SIGTERM (status {status}):\n{node.log()[-3000:]}"


def _diag(client, name, predicate, timeout, what):
    """The newest DiagnosticStatus ``name`` satisfying ``predicate``."""
    def find():
        for msg, _ in reversed(client.received["/diagnostics"]):
            s = H.diag_status(msg, name)
            if s is not None and predicate(s):
                return s
        return None
    return client.wait(find, timeout, what)


def _stand_at_the_origin(ros):
    """Put the robot back at (0, 0, 0), a rest, before planning: the move test leaves it at x = 1 m
    on the first riser of the stairs, where its pinned pose slides."""
    if ros["pose"] != (0.0, 0.0):
        client = ros["client"]
        k = client.count("/tracktrav/costmap")
        client.pub_pose.publish(client.pose(0.0, 0.0, 0.0))
        client.wait_new("/tracktrav/costmap", k, 120, "the cost map of the window moved back")
        ros["pose"] = (0.0, 0.0)


def _values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def _offline_nav2(dem, tmp, yaws=YAWS):
    from tracktrav.cli import main

    out = tmp / "offline.npz"
    assert main([
        "map", str(dem), "--robot", "talos", "--yaws", str(yaws), "--stride", str(STRIDE), "-o", str(out),
        "--no-png", "--no-tif", "--nav2", str(tmp / "offline.yaml")]) == 0
    return H.read_pgm_occupancy(tmp / "offline.pgm")


def _grid(msg) -> np.ndarray:
    return np.array(msg.data, np.int8).reshape(msg.info.height, msg.info.width)


@pytest.mark.slow
def test_costmap_equals_offline_map_nav2(ros, tmp_path):
    from tracktrav import Terrain

    first = ros["first"]
    dem = ros["record"] / "costmap_dem.npz"
    built = Terrain.load(dem)
    expected = _offline_nav2(dem, tmp_path)
    got = _grid(first)
    assert got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)
    assert first.info.resolution == pytest.approx(RES * STRIDE)
    assert first.info.origin.position.x == pytest.approx(built.origin[0] - RES * STRIDE / 2, abs=1e-9)
    assert first.info.origin.position.y == pytest.approx(built.origin[1] - RES * STRIDE / 2, abs=1e-9)
    assert first.header.frame_id == "map"
    n = int(round(WINDOW / (RES * STRIDE)))
    assert (got != -1).sum() == n * n  # the window's cells are assessed, the padding is unknown
    # the DEM the node built is the cloud's: every cell under the window has the generated height
    src = ros["terrain"]
    j0 = int(round((built.origin[0] - src.origin[0]) / RES))
    i0 = int(round((built.origin[1] - src.origin[1]) / RES))
    rows, cols = built.shape
    np.testing.assert_allclose(built.heights, src.heights[i0:i0 + rows, j0:j0 + cols], atol=1e-6)


@pytest.mark.slow
def test_goal_gives_path_and_trajectory_equal_to_offline_plan(ros):
    import tracktrav
    from tracktrav import Terrain
    from tracktrav.transforms import matrix_from_quat, rpy_from_matrix

    client = ros["client"]
    n_plan, n_traj = client.count("/tracktrav/plan"), client.count("/tracktrav/flipper_trajectory")
    goal = client.pose(-1.5, 1.0, 0.0)
    client.pub_goal.publish(goal)
    path_msg = client.wait_new("/tracktrav/plan", n_plan, 120, "the path")
    traj = client.wait_new("/tracktrav/flipper_trajectory", n_traj, 30, "the flipper trajectory")
    markers = client.wait_new("/tracktrav/markers", 0, 30, "the markers")

    dem = Terrain.load(ros["record"] / "plan_dem.npz")
    robot = tracktrav.RobotModel.load("talos")
    offline = tracktrav.plan(dem, robot, (0.0, 0.0, 0.0), (-1.5, 1.0))
    assert offline.found
    got = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path_msg.poses])
    np.testing.assert_array_equal(got, offline.pose[:, :3])
    for p, want in zip(path_msg.poses, offline.pose):
        q = p.pose.orientation
        rpy = rpy_from_matrix(matrix_from_quat([q.w, q.x, q.y, q.z]))
        np.testing.assert_allclose(np.angle(np.exp(1j * (np.array(rpy) - want[3:]))), 0.0, atol=1e-9)
    assert traj.joint_names == [f"{n}_joint" for n in offline.flipper_names]
    positions = np.array([pt.positions for pt in traj.points])
    np.testing.assert_array_equal(positions, offline.flipper_angles)
    # time_from_start: each step takes the longer of its metres at 0.3 m/s and its turn at 0.5 rad/s
    ds = np.abs(np.diff(offline.s))
    dyaw = np.abs(np.angle(np.exp(1j * np.diff(offline.states[:, 2]))))
    want_t = np.concatenate([[0.0], np.cumsum(np.maximum(ds / 0.3, dyaw / 0.5))])
    got_t = np.array([pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec for pt in traj.points])
    np.testing.assert_allclose(got_t, want_t, atol=1e-9)
    assert np.all(np.diff(got_t) > 0)
    namespaces = {m.ns for m in markers.markers}
    assert {"footprint", "support_polygon", "flipper_angles"} <= namespaces
    v = _values(_diag(client, PLAN, lambda s: s.level == b"\x00" and "path of" in s.message, 30, "planner OK"))
    assert float(v["plan_function_ms"]) <= float(v["plan_ms"]) + 0.1  # both ms (printed to 0.1), one inside the other


@pytest.mark.slow
def test_one_metre_move_resolves_only_new_cells(ros):
    from tracktrav.maps import CostMap

    client, rec = ros["client"], ros["record"]
    before = CostMap.load(rec / "costmap.npz")
    updates = int(_values(_diag(client, MAP, lambda s: "updates" in _values(s), 30, "map status"))["updates"])
    k = client.count("/tracktrav/costmap")
    client.pub_pose.publish(client.pose(1.0, 0.0, 0.0))
    ros["pose"] = (1.0, 0.0)
    moved = client.wait_new("/tracktrav/costmap", k, 60, "the moved cost map")
    status = _diag(client, MAP, lambda s: int(_values(s).get("updates", 0)) > updates, 30, "the move's status")
    v = _values(status)
    n = int(round(WINDOW / (RES * STRIDE)))
    shift = int(round(1.0 / (RES * STRIDE)))
    assert int(v["cells_entered"]) == shift * n
    assert int(v["cells_changed"]) == 0
    assert int(v["states_solved"]) == shift * n * YAWS
    assert not [key for key in v if key.endswith("_seconds")]  # every time in ms
    assert float(v["solve_ms"]) <= float(v["update_ms"]) + 0.1  # the update holds the solve (printed to 0.1 ms)
    after = CostMap.load(rec / "costmap.npz")
    # the overlap: cells [shift, n) of the old window are cells [0, n - shift) of the new one
    r0, c0 = np.argwhere(after.fits)[0]  # the window's first cell (after the padding)
    old = slice(r0, r0 + n), slice(c0 + shift, c0 + n)
    new = slice(r0, r0 + n), slice(c0, c0 + n - shift)
    for name in after.layer_names:
        a, b = before.layers[name][(slice(None),) + old], after.layers[name][(slice(None),) + new]
        assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), name  # bit for bit (NaN included)
    np.testing.assert_array_equal(before.rest[(slice(None),) + old], after.rest[(slice(None),) + new])
    g0, g1 = _grid(ros["first"]), _grid(moved)
    np.testing.assert_array_equal(g0[old], g1[new])


BAD_CLOUDS = [
    ("wrong fields", lambda pts: H.pointcloud2(pts, "map", fields=("a", "b", "c")), "has no field(s) x, y, z"),
    ("NaN-only", lambda pts: H.pointcloud2(np.full_like(pts, np.nan), "map"), "no point with finite x, y, z"),
    ("wrong frame", lambda pts: H.pointcloud2(pts, "odom"), "frame 'odom' is not map_frame 'map'"),
]


@pytest.mark.slow
def test_bad_inputs_log_once_report_and_node_answers_next(ros):
    client, node = ros["client"], ros["node"]
    pts = H.dem_points(ros["terrain"])[:2000]
    for what, make, text in BAD_CLOUDS:
        mark = len(node.log())
        client.pub_points.publish(make(pts))
        log = node.wait_log(text, 30, after=mark)
        assert log[mark:].count(text) == 1, what
        assert "Traceback" not in log
        _diag(client, TERRAIN, lambda s: s.level == b"\x01" and text in s.message, 30, f"WARN for {what}")
        # the next good cloud is merged (the same terrain: no cell changes, so no new map is due)
        merged = int(_values(_diag(client, TERRAIN, lambda s: "clouds_merged" in _values(s), 30, "merged")).get(
            "clouds_merged"))
        client.pub_points.publish(H.pointcloud2(pts, "map"))
        _diag(client, TERRAIN, lambda s: s.level == b"\x00" and int(_values(s).get("clouds_merged", 0)) > merged, 30,
              f"OK after {what}")
    bad_goals = [("off the map", (20.0, 0.0), "is off the map"), ("unknown terrain", (3.5, 3.5), "unknown terrain")]
    for what, (gx, gy), text in bad_goals:
        mark = len(node.log())
        client.pub_goal.publish(client.pose(gx, gy, 0.0))
        log = node.wait_log(text, 60, after=mark)
        assert log[mark:].count(text) == 1, what
        assert "Traceback" not in log
        _diag(client, PLAN, lambda s: s.level == b"\x02" and text in s.message, 30, f"ERROR for {what}")
    _stand_at_the_origin(ros)
    n_plan = client.count("/tracktrav/plan")
    client.pub_goal.publish(client.pose(-0.5, 1.0, 0.0))
    client.wait_new("/tracktrav/plan", n_plan, 120, "a path after the bad goals")
    assert node.proc.poll() is None


@pytest.mark.slow
def test_a_new_goal_cancels_the_plan_in_progress(ros):
    client, node = ros["client"], ros["node"]
    _stand_at_the_origin(ros)
    n_plan = client.count("/tracktrav/plan")
    mark = len(node.log())
    client.pub_goal.publish(client.pose(-3.5, -3.5, 0.0))  # on the plateau: unreachable, a long search
    node.wait_log("to (x=-3.50, y=-3.50)", 60, after=mark)  # it is running
    client.pub_goal.publish(client.pose(0.0, 1.0, 0.0))
    node.wait_log("plan cancelled: a new goal arrived", 60, after=mark)
    path = client.wait_new("/tracktrav/plan", n_plan, 120, "the second goal's path")
    end = path.poses[-1].pose.position
    assert math.hypot(end.x - 0.0, end.y - 1.0) < 0.2  # the second goal's, not the first's


@pytest.mark.slow
def test_parameters_out_of_range_or_read_only_are_refused_with_the_reason(ros):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    client = ros["client"]
    srv = client.node.create_client(SetParameters, "/tracktrav/set_parameters")
    assert srv.wait_for_service(timeout_sec=30)

    def set_one(name, value):
        v = (ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value) if isinstance(value, float)
             else ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value))
        future = srv.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=v)]))
        end = time.monotonic() + 30
        while not future.done() and time.monotonic() < end:
            time.sleep(0.02)
        assert future.done()
        return future.result().results[0]

    r = set_one("a_limit", 5.0)
    assert not r.successful and ("a_limit" in r.reason or "range" in r.reason.lower()), r.reason
    r = set_one("resolution", 0.05)
    assert not r.successful and "read-only" in r.reason.lower(), r.reason
    r = set_one("costmap_layer", "bogus")
    assert not r.successful and "must be one of" in r.reason, r.reason
    r = set_one("a_limit", 0.9)
    assert r.successful, r.reason


@pytest.mark.slow
def test_many_clouds_keep_up_or_drop_stale_and_memory_stays_flat(ros):
    """1,000 clouds at 40 Hz, each a 1 m patch of new heights (bench/bench_ros2.py sends the same
    clouds at 10 Hz): the node merges them or drops the stale ones, answers after the burst, and its
    RSS grows less than 50 MB after the first 50. Four times the bench's rate keeps the test at 25 s
    and loads the merge harder."""
    client, node = ros["client"], ros["node"]
    rng = np.random.default_rng(0)
    base = H.dem_points(ros["terrain"])
    near = base[(np.abs(base[:, 0] - 1.0) < 1.5) & (np.abs(base[:, 1]) < 1.5)]
    rss0 = None
    t0 = time.monotonic()
    period = 0.025  # 40 Hz: 25 s, mostly waiting
    for i in range(1000):
        cx, cy = rng.uniform(-0.3, 2.3), rng.uniform(-1.3, 1.3)
        patch = near[(np.abs(near[:, 0] - cx) < 0.5) & (np.abs(near[:, 1] - cy) < 0.5)].copy()
        patch[:, 2] += rng.uniform(0.0, 0.02)
        client.pub_points.publish(H.pointcloud2(patch, "map", client.stamp()))
        if i == 50:
            rss0 = node.rss_mb()
        time.sleep(max(0.0, t0 + period * (i + 1) - time.monotonic()))
    k = client.count("/tracktrav/costmap")
    client.pub_points.publish(H.pointcloud2(near, "map", client.stamp()))  # back to the generated terrain
    client.wait_new("/tracktrav/costmap", k, 60, "a map after the burst")
    s = _values(_diag(client, TERRAIN, lambda s: s.level == b"\x00", 30, "terrain status"))
    received, merged, dropped = int(s["clouds"]), int(s["clouds_merged"]), int(s["clouds_dropped"])
    assert merged + dropped <= received and merged > 0
    growth = node.rss_mb() - rss0
    assert growth < 50.0, f"RSS grew {growth:.1f} MB"
    assert node.proc.poll() is None


@pytest.mark.slow
def test_out_of_range_parameter_at_start_is_one_line_and_status_2(tmp_path):
    import subprocess
    import sys

    params = H.write_params(tmp_path / "p.yaml", {"yaws": 8})
    out = subprocess.run([sys.executable, "-m", "tracktrav", "ros2", "--params", str(params), "--ros-args", "-p",
                          "a_limit:=5.0"], capture_output=True, text=True, timeout=120,
                         env=H.ros_environment(H.domain_id(50)))
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "a_limit" in lines[0] and "Traceback" not in out.stderr, out.stderr


def test_attitude_conversions_round_trip():
    from tracktrav.ros2 import messages as M
    from tracktrav.transforms import matrix_from_quat, rpy_from_matrix

    for roll, pitch, yaw in ((0.0, 0.0, 0.0), (0.1, -0.3, 2.5), (-0.2, 0.4, -3.0)):
        q = M.quaternion(roll, pitch, yaw)
        got = rpy_from_matrix(matrix_from_quat([q.w, q.x, q.y, q.z]))
        np.testing.assert_allclose(got, (roll, pitch, yaw), atol=1e-12)
        flat = M.quaternion(0.0, 0.0, yaw)
        assert M.yaw_of(flat) == pytest.approx(yaw, abs=1e-12)


@pytest.mark.slow
def test_odometry_pose_and_another_map_frame(tmp_path):
    """``pose_type: odometry`` takes nav_msgs/Odometry on ~/pose; every output is in ``map_frame``."""
    from tracktrav.terrain import generators as g

    domain = H.domain_id(50)  # not the module's node's domain: it runs too, with the same names
    params = H.write_params(tmp_path / "p.yaml", {"window_size": 1.0, "yaws": 2, "pose_type": "odometry",
                                                   "map_frame": "odom"})
    node = H.NodeProcess(params, tmp_path / "node.log", domain)
    client = None
    try:
        node.wait_log("tracktrav ready", 120)
        client = H.Client(domain, odometry=True)
        client.wait_subscribers()
        from nav_msgs.msg import Odometry

        odom = Odometry()
        odom.header.frame_id = "odom"
        odom.pose.pose.position.x, odom.pose.pose.orientation.w = 0.4, 1.0
        client.pub_pose.publish(odom)
        client.pub_points.publish(H.pointcloud2(H.dem_points(g.make("plane", size=4.0, resolution=RES)), "odom"))
        grid = client.wait_new("/tracktrav/costmap", 0, 120, "the map")
        assert grid.header.frame_id == "odom"
        n = int(round(1.0 / (RES * STRIDE)))
        occ = _grid(grid)
        assert (occ != -1).sum() == n * n and (occ[occ != -1] < 100).all()  # flat ground: all traversable
        cols = np.flatnonzero((occ != -1).any(axis=0))
        centre_x = grid.info.origin.position.x + RES * STRIDE * (cols.mean() + 0.5)
        assert abs(centre_x - 0.4) <= RES * STRIDE  # the window follows the odometry's position
    finally:
        if client is not None:
            client.close()
        status = node.stop()
    assert status == 143, f"the node did not shut down on SIGTERM (status {status})"
