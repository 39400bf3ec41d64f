"""The ROS 2 node ``tracktrav``: terrain points in; cost maps, plans, the flipper schedule out (docs/ros2.md).

Threads: the executor (main thread) only stores what arrives; a *terrain* thread merges each cloud
into the world DEM as it comes; a *mapper* thread updates the rolling cost map, once for all the
clouds merged since its last update; a *planner* thread hands goals to a planning process
(`planworker`), which a new goal ends. A bad message costs one log line and a diagnostics
WARN/ERROR; nothing it touched is kept.

Clouds wait for the terrain thread in a queue of `CLOUD_QUEUE`; when they arrive faster than they
are merged (milliseconds each, unless the SVM surface or outlier removal is slow), the oldest
waiting one is dropped as stale and counted in the diagnostics. A solve slower than the clouds
drops nothing: the next update covers every cloud merged meanwhile.
"""

from __future__ import annotations

import collections
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, OccupancyGrid
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from ..errors import InputError, TracktravError
from ..maps.ros import OccupancyMapping, occupancy_from_costmap
from ..plan import PlanWeights
from ..robot import load_robot
from . import messages as M
from .params import PARAMS, check_value
from .planworker import PlanJob, PlanWorkers
from .window import RollingCostMap
from .world import WorldDem, lattice_index

#: clouds waiting for the terrain thread at most; past it the oldest is dropped as stale
CLOUD_QUEUE = 4
#: states of the prefetch ring solved at a time while nothing else is to do (about 0.05 s on 2 idle cores)
AHEAD_STATES = 512

MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)


def points_qos(reliability: str) -> QoSProfile:
    """QoS of ~/points. Best effort matches both best-effort (most lidar drivers) and reliable publishers,
    but a cloud sent in many UDP fragments is lost whole when one fragment is; reliable resends them."""
    policy = ReliabilityPolicy.RELIABLE if reliability == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(depth=CLOUD_QUEUE, reliability=policy, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST)

INPUT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                       history=HistoryPolicy.KEEP_LAST)


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def _descriptor(p) -> ParameterDescriptor:
    d = ParameterDescriptor(description=p.description, read_only=p.read_only)
    if p.choices:
        d.additional_constraints = "one of: " + ", ".join(p.choices)
    if p.low is not None and isinstance(p.default, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(p.low), to_value=float(p.high), step=0.0)]
    elif p.low is not None:
        d.integer_range = [IntegerRange(from_value=int(p.low), to_value=int(p.high), step=1)]
    return d


class Status:
    """One diagnostics entry: level, message and values, changed by the thread that owns it."""

    def __init__(self, name: str):
        self.name, self.level, self.message, self.values = name, "OK", "waiting", {}
        self.last_error = ""

    def set(self, level: str, message: str, **values) -> None:
        self.level, self.message = level, message
        if level != "OK":
            self.last_error = message
        self.values.update(values)
        self.values["last_error"] = self.last_error

    def entry(self):
        return (self.name, self.level, self.message, dict(self.values))


class TracktravNode(Node):
    """The node (module docstring; topics and parameters in docs/ros2.md)."""

    def __init__(self):
        super().__init__("tracktrav")
        for p in PARAMS:
            try:
                self.declare_parameter(p.name, p.default, _descriptor(p))
            except Exception as exc:  # noqa: BLE001 - rclpy's exceptions for an out-of-range or mistyped value
                raise InputError(f"parameter {p.name}: {_one_line(exc)}") from None
            try:
                check_value(p.name, self.get_parameter(p.name).value)
            except TracktravError as exc:
                raise InputError(f"parameter {p.name}: {_one_line(exc)}") from None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.cfg = {p.name: self.get_parameter(p.name).value for p in PARAMS}
        cfg = self.cfg
        self.robot = load_robot(cfg["robot"])
        res, stride = cfg["resolution"], cfg["stride"]
        n = max(1, int(round(cfg["window_size"] / (res * stride))))
        self.world = WorldDem(res, max(2, int(round(cfg["map_size"] / res))))
        ring = int(round(cfg["prefetch"] / (res * stride)))
        self.rolling = RollingCostMap(self.robot, res, stride, n, cfg["yaws"], cfg["method"], ring=ring)
        self.frame = cfg["map_frame"]

        self.pub_costmap = self.create_publisher(OccupancyGrid, "~/costmap", MAP_QOS)
        self.pub_yaw = ([self.create_publisher(OccupancyGrid, f"~/costmap_yaw{k}", MAP_QOS)
                         for k in range(cfg["yaws"])] if cfg["per_yaw"] else [])
        self.pub_plan = self.create_publisher(PathMsg, "~/plan", MAP_QOS)
        self.pub_traj = self.create_publisher(JointTrajectory, "~/flipper_trajectory", MAP_QOS)
        self.pub_markers = self.create_publisher(MarkerArray, "~/markers", MAP_QOS)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)

        self._lock = threading.Lock()
        self._world_lock = threading.Lock()  # the mapper writes the world while the planner cuts from it
        self._wake_map = threading.Event()
        self._wake_terrain = threading.Event()
        self._changes: list = []  # (changed cells, start) of the clouds merged since the last map update
        self._newest_cloud = None  # (stamp, receive time, merge ms) of the newest of them
        self._wake_plan = threading.Event()
        self._stop = threading.Event()
        self._clouds: collections.deque = collections.deque()
        self._pose = None  # (x, y, yaw, stamp)
        self._goal = None
        self._cancel = threading.Event()
        self.counts = collections.Counter()
        self.st_terrain, self.st_map, self.st_plan = (Status("tracktrav: terrain"), Status("tracktrav: cost map"),
                                                      Status("tracktrav: planner"))

        self.create_subscription(PointCloud2, "~/points", self._on_points, points_qos(cfg["points_reliability"]))
        pose_type = Odometry if cfg["pose_type"] == "odometry" else PoseStamped
        self.create_subscription(pose_type, "~/pose", self._on_pose, INPUT_QOS)
        self.create_subscription(PoseStamped, "/goal_pose", self._on_goal, INPUT_QOS)
        self.create_timer(1.0 / cfg["publish_rate"], self.publish_diagnostics)

        self.workers = PlanWorkers(cfg["robot"])
        self._threads = [threading.Thread(target=self._guard, args=(self._terrain_loop,), name="tracktrav-terrain",
                                          daemon=True),
                         threading.Thread(target=self._guard, args=(self._map_loop,), name="tracktrav-mapper",
                                          daemon=True),
                         threading.Thread(target=self._guard, args=(self._plan_loop,), name="tracktrav-planner",
                                          daemon=True)]
        for t in self._threads:
            t.start()
        self.get_logger().info(f"tracktrav ready: robot {self.robot.name}, window {n} x {n} cells at "
                               f"{res * stride:g} m x {cfg['yaws']} yaws ({n * n * cfg['yaws']} states), "
                               f"frame {self.frame}")

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            try:
                check_value(p.name, p.value)
            except TracktravError as exc:
                return SetParametersResult(successful=False, reason=_one_line(exc))
        with self._lock:
            for p in params:
                self.cfg[p.name] = p.value
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ callbacks (executor thread)
    def _bad(self, status: Status, level: str, what: str) -> None:
        """One log line and a diagnostics entry for a message that was refused."""
        self.counts[f"{status.name}:{level}"] += 1
        status.set(level, what)
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == "ERROR":
            self.get_logger().error(what)
        else:
            self.get_logger().warning(what)
        self.publish_diagnostics()

    def _check_frame(self, frame_id: str, what: str, status: Status) -> bool:
        if frame_id == self.frame:
            return True
        self._bad(status, "WARN", f"{what} refused: frame {frame_id!r} is not map_frame {self.frame!r} (transform "
                                  "it upstream or set map_frame)")
        return False

    def _on_points(self, msg: PointCloud2) -> None:
        self.counts["clouds"] += 1
        if not self._check_frame(msg.header.frame_id, "point cloud", self.st_terrain):
            return
        with self._lock:
            if len(self._clouds) >= CLOUD_QUEUE:
                self._clouds.popleft()
                self.counts["clouds_dropped"] += 1
            self._clouds.append((msg, time.perf_counter()))
        self._wake_terrain.set()

    def _on_pose(self, msg) -> None:
        pose = msg.pose.pose if isinstance(msg, Odometry) else msg.pose
        if not self._check_frame(msg.header.frame_id, "pose", self.st_map):
            return
        p, q = pose.position, pose.orientation
        values = (p.x, p.y, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values) or abs(q.x) + abs(q.y) + abs(q.z) + abs(q.w) == 0:
            self._bad(self.st_map, "WARN", "pose refused: its position or orientation is not finite (or a zero "
                                           "quaternion)")
            return
        with self._lock:
            self._pose = (p.x, p.y, M.yaw_of(q), msg.header.stamp)
        self._wake_map.set()

    def _on_goal(self, msg: PoseStamped) -> None:
        if not self._check_frame(msg.header.frame_id, "goal", self.st_plan):
            return
        with self._lock:
            self._goal = msg
            self._cancel.set()  # the plan in progress, if any, is ended
        self._wake_plan.set()

    # ------------------------------------------------------------------ the mapper
    def _guard(self, loop) -> None:
        """Run a thread's loop; an unexpected error is logged and the loop goes on (the node never dies of it)."""
        while not self._stop.is_set():
            try:
                loop()
                return
            except Exception as exc:  # noqa: BLE001 - reported, and the thread restarts its loop
                if self._stop.is_set():  # shutting down: the publishers are going
                    return
                self.get_logger().error(f"internal error in {threading.current_thread().name}: "
                                        f"{type(exc).__name__}: {_one_line(exc)}")
                name = threading.current_thread().name
                status = (self.st_plan if "planner" in name else self.st_terrain if "terrain" in name
                          else self.st_map)
                status.set("ERROR", f"{type(exc).__name__}: {_one_line(exc)}")
                time.sleep(0.1)

    def _terrain_loop(self) -> None:
        """Merge every cloud into the world as it comes (cheap), keeping the changed cells for the mapper."""
        while not self._stop.is_set():
            self._wake_terrain.wait(0.2)
            self._wake_terrain.clear()
            while True:
                with self._lock:
                    if not self._clouds:
                        break
                    msg, received = self._clouds.popleft()
                t0 = time.perf_counter()
                merged = self._merge_cloud(msg)
                if merged is not None and merged[0].any():  # a cloud that changed no height needs no update
                    with self._lock:
                        self._changes.append(merged)
                        self._newest_cloud = (msg.header.stamp, received, 1e3 * (time.perf_counter() - t0))
                    self._wake_map.set()

    def _map_loop(self) -> None:
        """Solve what the clouds and the moves since the last update need, then publish (one solve for
        all the clouds merged meanwhile)."""
        centre = None
        while not self._stop.is_set():
            ahead = centre is not None and self.rolling.unsolved() > 0  # the prefetch ring has work
            self._wake_map.wait(0.0 if ahead else 0.2)
            self._wake_map.clear()
            with self._lock:
                pose, newest = self._pose, self._newest_cloud
                if pose is None or self.world.empty:
                    continue
                cell = self.rolling.stride * self.rolling.resolution
                new_centre = (lattice_index(pose[0], cell), lattice_index(pose[1], cell))
                idle = not self._changes and new_centre == centre
                if idle and not ahead:
                    continue
                if not idle:
                    changes, self._changes, self._newest_cloud = self._changes, [], None
            if idle:  # nothing new: a small chunk of the ring, so a new message waits at most that long
                report = self.rolling.solve_ahead(AHEAD_STATES)
                self.counts["states_ahead"] += report.states
                self.st_map.values["states_solved_ahead"] = self.counts["states_ahead"]
                self.st_map.values["cells_unsolved"] = self.rolling.unsolved()
                continue
            stamp, t_in, merge_ms = newest if newest is not None and changes else (pose[3], None, None)
            centre = new_centre
            t_solve = time.perf_counter()
            with self._world_lock:
                moved = self.rolling.prepare(self.world, pose[0], pose[1], changes)
            report = self.rolling.solve(*moved)
            t_publish = time.perf_counter()
            self._publish_costmap(stamp)
            t_end = time.perf_counter()
            rate = 1e3 * report.states / report.wall_ms if report.wall_ms > 0 else float("nan")
            counts = " ".join(f"{k}={v}" for k, v in sorted(report.status_counts.items()))
            self.counts["map_updates"] += 1
            self.st_map.set("OK", f"{report.states} states solved in {report.wall_ms / 1e3:.3f} s",
                            states_solved=report.states, solve_ms=f"{report.wall_ms:.1f}", states_per_second=f"{rate:.0f}",
                            cells_entered=report.cells_entered, cells_changed=report.cells_changed,
                            status_counts=counts or "-", updates=self.counts["map_updates"],
                            clouds_in_update=len(changes), cells_unsolved=self.rolling.unsolved(),
                            merge_ms=f"{merge_ms:.1f}" if merge_ms is not None else "-",
                            update_ms=f"{1e3 * (t_publish - t_solve):.1f}", publish_ms=f"{1e3 * (t_end - t_publish):.1f}",
                            cloud_to_map_ms=f"{1e3 * (t_end - t_in):.1f}" if t_in else "-")

    def _merge_cloud(self, msg):
        from ..terrain.io.importer import points_to_dem

        cfg = self.cfg
        try:
            points = M.cloud_points(msg)
            k = int(cfg["outlier_neighbors"])
            layers = points_to_dem(points, self.world.resolution, statistic=cfg["statistic"],
                                   max_hole=cfg["max_hole"], min_points=cfg["min_points"], method=cfg["cloud_method"],
                                   outliers=(k, cfg["outlier_std_ratio"]) if k > 0 else None)
            with self._world_lock:
                merged = self.world.merge(layers)
        except TracktravError as exc:
            self._bad(self.st_terrain, "WARN", f"point cloud refused: {_one_line(exc)}")
            return None
        self.counts["clouds_merged"] += 1
        self.st_terrain.set("OK", f"{len(points)} points merged", clouds=self.counts["clouds"],
                            clouds_merged=self.counts["clouds_merged"], clouds_dropped=self.counts["clouds_dropped"],
                            world_cells=f"{self.world.heights.shape[0]} x {self.world.heights.shape[1]}")
        return merged

    def _publish_costmap(self, stamp) -> None:
        cfg = self.cfg
        lethal = cfg["lethal"] or None
        mapping = OccupancyMapping(layer=cfg["costmap_layer"], lethal=lethal, invalid=cfg["invalid"])
        terrain = self.rolling.view_terrain()
        cm = self.rolling.costmap()
        self._record("costmap_dem.npz", terrain)
        self._record("costmap.npz", cm)
        occ = occupancy_from_costmap(cm, mapping, terrain)
        self.pub_costmap.publish(M.occupancy_grid(occ, cm.resolution, cm.origin, self.frame, stamp))
        for k, pub in enumerate(self.pub_yaw):
            one = self.rolling.costmap(yaw_index=k)
            pub.publish(M.occupancy_grid(occupancy_from_costmap(one, mapping, terrain), one.resolution, one.origin,
                                         self.frame, stamp))

    def _record(self, name: str, item) -> None:
        """Save a `Terrain` or `CostMap` the node used to ``record_dir`` (replaced whole: readers never see half)."""
        folder = self.cfg["record_dir"]
        if folder:
            try:
                Path(folder).mkdir(parents=True, exist_ok=True)
                tmp = Path(folder) / f".{name}.tmp.npz"
                item.save(tmp)
                os.replace(tmp, Path(folder) / name)
            except (OSError, TracktravError) as exc:
                self._bad(self.st_map, "WARN", f"record_dir: cannot write {name} in {folder}: {_one_line(exc)}")

    # ------------------------------------------------------------------ the planner
    def _plan_loop(self) -> None:
        if self.workers.wait_ready(600):
            self.get_logger().info("planner ready (its process has loaded the solver)")
        else:
            self._bad(self.st_plan, "ERROR", "the planner process did not start: a spare takes its place")
        while not self._stop.is_set():
            self._wake_plan.wait(0.2)
            self._wake_plan.clear()
            with self._lock:
                goal, self._goal = self._goal, None
                cancel = self._cancel = threading.Event()
                pose = self._pose
            if goal is not None:
                self._plan(goal, pose, cancel)

    def _plan(self, goal: PoseStamped, pose, cancel: threading.Event) -> None:
        t0 = time.perf_counter()
        cfg = dict(self.cfg)
        g = goal.pose
        gx, gy = g.position.x, g.position.y
        if not (math.isfinite(gx) and math.isfinite(gy)):
            self._bad(self.st_plan, "ERROR", "goal refused: its position is not finite")
            return
        if pose is None:
            self._bad(self.st_plan, "ERROR", "goal refused: no pose has arrived on ~/pose (the start is unknown)")
            return
        with self._world_lock:
            world = None if self.world.empty else self.world.terrain()
        if world is None:
            self._bad(self.st_plan, "ERROR", "goal refused: no terrain yet (no point cloud has arrived)")
            return
        if not world.contains(gx, gy):
            x0, x1, y0, y1 = world.bounds
            self._bad(self.st_plan, "ERROR", f"goal refused: (x={gx:.2f}, y={gy:.2f}) is off the map (x in "
                                             f"[{x0:.2f}, {x1:.2f}], y in [{y0:.2f}, {y1:.2f}] m)")
            return
        terrain = self._plan_terrain(world, pose, (gx, gy), cfg["plan_margin"])
        self._record("plan_dem.npz", terrain)
        goal_xy = (gx, gy, M.yaw_of(g.orientation)) if cfg["goal_heading"] else (gx, gy)
        weights = PlanWeights(G=cfg["weight_G"], O=cfg["weight_O"], A=cfg["weight_A"], reverse=cfg["weight_reverse"],
                              turn=cfg["weight_turn"])
        kwargs = dict(method=cfg["method"], weights=weights, headings=cfg["headings"], a_limit=cfg["a_limit"],
                      heuristic_weight=cfg["heuristic_weight"], max_states=cfg["max_states"])
        job = PlanJob(terrain.heights, terrain.resolution, terrain.origin, (pose[0], pose[1], pose[2]), goal_xy,
                      kwargs, cfg["marker_waypoints"])
        self.get_logger().info(f"planning from (x={pose[0]:.2f}, y={pose[1]:.2f}) to (x={gx:.2f}, y={gy:.2f})")
        reply = self.workers.run(job, cancel)
        seconds = time.perf_counter() - t0
        if reply is None:
            self.counts["plans_cancelled"] += 1
            self.get_logger().info("plan cancelled: a new goal arrived")
            self.st_plan.set(self.st_plan.level, self.st_plan.message, plans_cancelled=self.counts["plans_cancelled"])
            return
        kind = reply[0]
        if kind == "input":
            self._bad(self.st_plan, "ERROR", f"goal refused: {_one_line(reply[1])}")
            return
        if kind == "failed":
            self._bad(self.st_plan, "ERROR", f"planning failed: {_one_line(reply[1])}")
            return
        path, polygons = reply[1], reply[2]
        stats = path.stats
        if not path.found:
            self._bad(self.st_plan, "WARN", f"no path to (x={gx:.2f}, y={gy:.2f}): {path.reason}")
            return
        stamp = goal.header.stamp
        self.pub_plan.publish(M.path_message(path, self.frame, stamp))
        # stamp 0: a trajectory controller starts it on receipt (a past stamp would skip its first points)
        self.pub_traj.publish(M.flipper_trajectory(path, cfg["nominal_speed"], cfg["nominal_turn_rate"],
                                                   cfg["base_frame"], Time()))
        self.pub_markers.publish(M.markers(path, self.robot, polygons, self.frame, stamp))
        self.counts["plans"] += 1
        self.st_plan.set("OK", f"path of {path.length:.2f} m, {len(path)} waypoints in {seconds:.3f} s",
                         plans=self.counts["plans"], plan_ms=f"{1e3 * seconds:.1f}",
                         states_evaluated=stats.get("states_evaluated", "-"),
                         plan_function_ms=f"{stats.get('timings_ms', {}).get('total', float('nan')):.1f}",
                         plans_cancelled=self.counts["plans_cancelled"])

    @staticmethod
    def _plan_terrain(world, pose, goal, margin: float):
        """The world cut to the start-goal box grown by ``margin`` metres (the planner's lattice covers it)."""
        from ..terrain.dem import Terrain

        res = world.resolution
        x0, x1 = min(pose[0], goal[0]) - margin, max(pose[0], goal[0]) + margin
        y0, y1 = min(pose[1], goal[1]) - margin, max(pose[1], goal[1]) + margin
        j0 = max(0, int(math.floor((x0 - world.origin[0]) / res)))
        i0 = max(0, int(math.floor((y0 - world.origin[1]) / res)))
        j1 = min(world.shape[1], int(math.ceil((x1 - world.origin[0]) / res)) + 1)
        i1 = min(world.shape[0], int(math.ceil((y1 - world.origin[1]) / res)) + 1)
        gi0 = lattice_index(world.origin[1], res) + i0
        gj0 = lattice_index(world.origin[0], res) + j0
        return Terrain(np.ascontiguousarray(world.heights[i0:i1, j0:j1]), res, np.array([gj0 * res, gi0 * res]))

    # ------------------------------------------------------------------ diagnostics
    def publish_diagnostics(self) -> None:
        import resource

        rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        self.st_map.values["peak_rss_mb"] = f"{rss_mb:.0f}"
        entries = [s.entry() for s in (self.st_terrain, self.st_map, self.st_plan)]
        self.pub_diag.publish(M.diagnostics(self.get_clock().now().to_msg(), entries))

    def close(self) -> bool:
        """Stop the threads and the planning processes; True when a thread is still busy (a solve in flight)."""
        self._stop.set()
        self._cancel.set()
        self.workers.close()
        end = time.monotonic() + 2.0
        for t in self._threads:
            t.join(max(0.0, end - time.monotonic()))
        return any(t.is_alive() for t in self._threads)


def run(params_file: str | None, ros_args: list[str]) -> int:
    """Start the node and spin until Ctrl-C / SIGTERM; returns the exit status."""
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    args = ["tracktrav"]
    if params_file or ros_args:
        args.append("--ros-args")
        if params_file:
            args += ["--params-file", params_file]
        args += [a for a in ros_args if a != "--ros-args"]
    try:
        # no rclpy signal handlers: Ctrl-C (KeyboardInterrupt) and SIGTERM (SystemExit, from the CLI) end the
        # spin here, and the threads stop before the context goes (theirs would vanish under them)
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's parse errors of --ros-args and of the params file
        raise InputError(f"ROS arguments refused: {_one_line(exc)}") from None
    import faulthandler
    import signal

    faulthandler.register(signal.SIGUSR1, all_threads=True)  # `kill -USR1 PID`: every thread's stack on stderr
    node, status, busy = None, 0, False
    try:
        node = TracktravNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.2)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        return 0
    except SystemExit as exc:  # SIGTERM, from the CLI
        status = exc.code if isinstance(exc.code, int) else 1
        raise
    finally:
        if node is not None:
            busy = node.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
        if busy:
            # a solve in flight: the solver's thread pool would hold the interpreter's exit until it ends
            # (seconds); everything else is shut, so leave now
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(status)
