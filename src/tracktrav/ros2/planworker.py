"""Planning in a worker process, so a plan can be cancelled (the process is ended) and never holds
the node's interpreter (no ROS here).

`PlanWorkers` keeps one warm worker and one spare: a job runs on the warm one; a cancel ends that
process, the spare takes its place at once and a new spare starts in the background. A worker
loads the robot and plans once on a small flat terrain first, so the compiled solver is loaded
before the first goal.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from dataclasses import dataclass

import numpy as np


@dataclass
class PlanJob:
    """One request: the terrain (heights, resolution, origin), start (x, y, yaw), goal (x, y[, yaw]),
    the keyword arguments of `tracktrav.plan`, and the waypoints to assess for markers."""

    heights: np.ndarray
    resolution: float
    origin: np.ndarray
    start: tuple
    goal: tuple
    kwargs: dict
    marker_waypoints: int


def marker_indices(n_waypoints: int, wanted: int) -> np.ndarray:
    """Up to ``wanted`` waypoint indices evenly along a path of ``n_waypoints``, first and last included."""
    if wanted <= 0 or n_waypoints == 0:
        return np.zeros(0, np.int64)
    return np.unique(np.rint(np.linspace(0, n_waypoints - 1, min(wanted, n_waypoints))).astype(np.int64))


def _solve(robot, job: PlanJob):
    import tracktrav
    from ..terrain.dem import Terrain

    terrain = Terrain(job.heights, job.resolution, job.origin)
    path = tracktrav.plan(terrain, robot, job.start, job.goal, **job.kwargs)
    polygons = []
    for i in marker_indices(len(path), job.marker_waypoints if path.found else 0):
        x, y, yaw = path.states[i]
        a = tracktrav.assess(terrain, robot, float(x), float(y), float(yaw), method="quasistatic")
        polygons.append((int(i), np.asarray(a.support_polygon, float)))
    return path, polygons


def serve(conn, robot_spec: str, parent_pid: int) -> None:
    """The worker's loop: ``("ready",)`` once warm, then one reply per job, until ``None`` arrives."""
    import signal

    from .._procs import die_with_parent

    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the node ends its workers
    from ..errors import TracktravError
    from ..robot import load_robot

    robot = load_robot(robot_spec)
    flat = PlanJob(np.zeros((41, 41)), 0.1, np.array([-2.0, -2.0]), (-0.6, 0.0, 0.0), (0.6, 0.0), {}, 1)
    try:
        _solve(robot, flat)  # loads the compiled solver
    except TracktravError:
        pass
    conn.send(("ready",))
    while True:
        job = conn.recv()
        if job is None:
            return
        try:
            conn.send(("path",) + _solve(robot, job))
        except TracktravError as exc:
            conn.send(("input", str(exc)))
        except Exception as exc:  # noqa: BLE001 - the node reports it and keeps running
            conn.send(("failed", f"{type(exc).__name__}: {exc}"))


class _Worker:
    def __init__(self, ctx, robot_spec: str):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=serve, args=(child, robot_spec, os.getpid()), daemon=True,
                                name="tracktrav-planner")
        self.proc.start()
        child.close()
        self.ready = False

    def wait_ready(self, cancel: threading.Event | None) -> bool:
        while not self.ready:
            if cancel is not None and cancel.is_set():
                return False
            if not self.proc.is_alive():
                raise RuntimeError(f"the planner process exited (status {self.proc.exitcode}) before it was ready")
            if self.conn.poll(0.02):
                self.ready = self.conn.recv() == ("ready",)
        return True

    def stop(self) -> None:
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5)
        self.conn.close()


class PlanWorkers:
    """A warm planning process and a spare; `run` plans one job, ended early by ``cancel``."""

    def __init__(self, robot_spec: str):
        self._ctx = multiprocessing.get_context("spawn")  # no fork of a process with DDS threads
        self._robot = robot_spec
        self._lock = threading.Lock()
        self.current = _Worker(self._ctx, robot_spec)
        self.spare = _Worker(self._ctx, robot_spec)

    def _replace_current(self) -> None:
        with self._lock:
            self.current.stop()
            self.current, self.spare = self.spare, _Worker(self._ctx, self._robot)

    def run(self, job: PlanJob, cancel: threading.Event):
        """Plan ``job``; returns the worker's reply (``("path", Path, polygons)``, ``("input", reason)``
        or ``("failed", reason)``), or None when ``cancel`` was set first (the process is ended)."""
        w = self.current
        try:
            if not w.wait_ready(cancel):
                return None
        except RuntimeError as exc:  # the process died starting: the spare takes its place
            self._replace_current()
            return ("failed", str(exc))
        w.conn.send(job)
        while True:
            if w.conn.poll(0.01):
                return w.conn.recv()
            if cancel.is_set():
                self._replace_current()
                return None
            if not w.proc.is_alive():
                code = w.proc.exitcode
                self._replace_current()
                return ("failed", f"the planner process ended (status {code})")

    def wait_ready(self, timeout: float) -> bool:
        """Wait until the warm worker is ready (for start-up and tests); False on timeout."""
        end = time.monotonic() + timeout
        cancel = threading.Event()
        timer = threading.Timer(max(0.0, end - time.monotonic()), cancel.set)
        timer.start()
        try:
            return self.current.wait_ready(cancel)
        except RuntimeError:  # the process died starting: the spare takes its place
            self._replace_current()
            return False
        finally:
            timer.cancel()

    def close(self) -> None:
        for w in (self.current, self.spare):
            try:
                if w.proc.is_alive() and w.ready:
                    w.conn.send(None)
            except (OSError, ValueError):
                pass
            w.stop()
