"""The live ROS 2 node end to end over DDS on loopback (issue 22's targets).

The node runs as ``python -m tracktrav ros2`` in its own process; this script is a real rclpy
client. Talos, a window of 8 m x 8 m at 0.1 m, stride 2, 16 yaws (40 x 40 cells, 25,600 states).
Latency is message in to message out by timestamps: each output's ``header.stamp`` is the stamp of
the input that caused it, and the client's receive time (the same clock, one machine) minus it is
the latency.

1. cloud to the first full cost map (a 22 m x 22 m cloud, 48,400 points); then clouds whose every
   height moved 1 mm (every state is solved again: a full map each time);
2. a 1 m move of the window to the updated map (5 columns of 40 cells enter: 3,200 states);
3. a goal 10 m away to the Path (the planner's process is warm);
4. 1,000 clouds at 10 Hz (each a 1 m patch of new heights): clouds merged, dropped (stale, by
   design), the lag of the last one, and the node's RSS growth after the first 50;
5. a second node with ``prefetch: 1.0``: once the ring around the window is solved (while idle),
   1 m moves of the window onward (x = 1, 2, ... m) to the updated map.

Run: .venv/bin/python bench/bench_ros2.py [--repeats 3] [--clouds 1000]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import _ros2_helpers as H  # noqa: E402

TARGETS = {"cloud to first full cost map": 3.0, "1 m window move to updated map": 0.6, "goal 10 m away to Path": 1.5,
           "1 m window move, prefetch": 0.6}


def terrain():
    """22 m x 22 m at 0.1 m: gentle roughness (2 cm), a 0.1 m step across x = 4 m, from (-6, -6)."""
    from tracktrav.terrain import Terrain
    from tracktrav.terrain import generators as g

    t = g.make("rough", size=22.0, resolution=0.1, roughness=0.02, rng=np.random.default_rng(1))
    x, _ = H._xy(t)
    origin = t.origin + 5.0  # centre (5, 5): the window at (0, 0) and a goal at (10, 0) both inside
    return Terrain(t.heights + np.where(x + 5.0 > 4.0, 0.1, 0.0), 0.1, origin)


def stamp_seconds(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def latency(client, topic, after, stamp, timeout):
    """Seconds from ``stamp`` (the input's) to the receipt of the first output past ``after`` that carries it."""
    want = stamp_seconds(stamp)

    def find():
        for msg, _ in client.received[topic][after:]:
            if abs(stamp_seconds(msg.header.stamp) - want) < 1e-9:
                return msg
        return None
    client.wait(find, timeout, f"{topic} stamped {want:.3f}")
    return time.time() - want, find()


def diag_values(client, name, key=None, above=-1, timeout=10.0):
    """The newest values of diagnostics status ``name``; with ``key``, wait for one whose ``key`` > ``above``
    (the status of the update just measured: diagnostics go out at 1 Hz)."""
    def find():
        for msg, _ in reversed(client.received["/diagnostics"]):
            s = H.diag_status(msg, name)
            if s is not None:
                v = {kv.key: kv.value for kv in s.values}
                if key is None or int(v.get(key, -1)) > above:
                    return v
        return None
    if key is None:
        with client._cond:
            return find() or {}
    return client.wait(find, timeout, f"diagnostics {name} {key} > {above}")


def counter(client, name, key):
    return int(diag_values(client, name).get(key, 0))


def measured(client, publisher, msg, stamp, topic, status, key, timeout):
    """Publish ``msg`` (stamped ``stamp``) and wait for the output on ``topic`` that carries the stamp:
    (seconds end to end, that output, the values of diagnostics ``status`` once its ``key`` counts it)."""
    n = client.count(topic)
    done = counter(client, status, key)
    publisher.publish(msg)
    sec, out = latency(client, topic, n, stamp, timeout)
    return sec, out, diag_values(client, status, key, done)


def prefetch_moves(d, domain, args):
    """A second node with `prefetch`: the ring around the window is solved while it idles, then 1 m moves."""
    params = H.write_params(d / "prefetch.yaml", {"robot": "talos", "window_size": 8.0, "resolution": 0.1,
                                                   "stride": 2, "yaws": 16, "points_reliability": "reliable",
                                                   "prefetch": args.prefetch})
    node = H.NodeProcess(params, d / "node_prefetch.log", domain)
    moves = []
    try:
        node.wait_log("planner ready", 300)
        client = H.Client(domain)
        client.wait_subscribers()
        client.pub_pose.publish(client.pose(0.0, 0.0, 0.0))
        time.sleep(0.5)
        client.pub_points.publish(H.pointcloud2(H.dem_points(terrain()), "map", client.stamp()))
        client.wait_new("/tracktrav/costmap", 0, 300, "the first map")
        updates = 1
        for k in range(2 * args.repeats):
            # the ring solved since the last update: the newest status says so, and counts that update
            t0 = time.monotonic()
            client.wait(lambda: _ring_done(client, updates), 600, "the ring solved")
            ring_s = time.monotonic() - t0
            x = float(k + 1)  # onward, 1 m at a time: each move needs the ring's far strip solved anew
            stamp = client.stamp()
            n = client.count("/tracktrav/costmap")
            client.pub_pose.publish(client.pose(x, 0.0, 0.0, stamp=stamp))
            sec, _ = latency(client, "/tracktrav/costmap", n, stamp, 120)
            v = diag_values(client, "tracktrav: cost map", "updates", updates)
            updates = int(v["updates"])
            moves.append(sec)
            print(f"prefetch {args.prefetch:g} m, move to x={x:g}: map in {sec:.3f} s ({v.get('states_solved')} states "
                  f"solved at the move; {ring_s:.1f} s were left to solve the ring before it)")
        client.close()
    finally:
        node.stop()
    return moves[0], statistics.median(moves)


def _ring_done(client, updates: int) -> bool:
    """The newest cost map status counts ``updates`` or more and no unsolved cell (call with the lock held)."""
    for msg, _ in reversed(client.received["/diagnostics"]):
        s = H.diag_status(msg, "tracktrav: cost map")
        if s is not None:
            v = {kv.key: kv.value for kv in s.values}
            return int(v.get("updates", 0)) >= updates and v.get("cells_unsolved") == "0"
    return False


def print_table(rows) -> None:
    print("\n| step | target | first | median |\n|---|---|---|---|")
    for name, (first, med) in rows.items():
        target = TARGETS["1 m window move, prefetch" if "prefetch" in name else name]
        ok = "met" if (med if med is not None else first) <= target else "MISSED"
        print(f"| {name} | <= {target:g} s | {first:.3f} s | "
              f"{'-' if med is None else f'{med:.3f} s'} ({ok}) |")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clouds", type=int, default=1000)
    ap.add_argument("--prefetch", type=float, default=1.0, help="m of prefetch ring of the second node (0: skip it)")
    ap.add_argument("--only-prefetch", action="store_true", help="run the second node's part only")
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    d = Path(tempfile.mkdtemp(prefix="bench_ros2_"))
    domain = H.domain_id()
    params = H.write_params(d / "params.yaml", {"robot": "talos", "window_size": 8.0, "resolution": 0.1, "stride": 2,
                                                 "yaws": 16, "marker_waypoints": 5,
                                                 "points_reliability": "reliable"})
    rows = {}
    t = terrain()
    if args.only_prefetch:
        rows[f"1 m window move, prefetch {args.prefetch:g} m"] = prefetch_moves(d, domain, args)
        print_table(rows)
        return 0
    node = H.NodeProcess(params, d / "node.log", domain)
    try:
        t0 = time.monotonic()
        node.wait_log("tracktrav ready", 180)
        node.wait_log("planner ready", 300)
        print(f"node up and planner warm in {time.monotonic() - t0:.1f} s")
        client = H.Client(domain)
        client.wait_subscribers()
        pts = H.dem_points(t)
        client.pub_pose.publish(client.pose(0.0, 0.0, 0.0))
        time.sleep(0.5)
        full = []
        for k in range(args.repeats):
            shifted = pts.copy()
            shifted[:, 2] += 0.001 * k
            stamp = client.stamp()
            sec, _, v = measured(client, client.pub_points, H.pointcloud2(shifted, "map", stamp), stamp,
                                 "/tracktrav/costmap", "tracktrav: cost map", "updates", 300)
            full.append(sec)
            print(f"cloud {k}: {len(pts)} points -> full map in {sec:.3f} s end to end (in the node: merge "
                  f"{v.get('merge_ms')} ms, {v.get('states_solved')} states solved in {v.get('solve_ms')} ms, "
                  f"update {v.get('update_ms')} ms, publish {v.get('publish_ms')} ms)")
        rows["cloud to first full cost map"] = (full[0], statistics.median(full[1:]) if len(full) > 1 else None)

        moves = []
        for k in range(2 * args.repeats):
            x = 1.0 if k % 2 == 0 else 0.0
            stamp = client.stamp()
            sec, _, v = measured(client, client.pub_pose, client.pose(x, 0.0, 0.0, stamp=stamp), stamp,
                                 "/tracktrav/costmap", "tracktrav: cost map", "updates", 120)
            moves.append(sec)
            print(f"move to x={x:g}: map in {sec:.3f} s ({v.get('cells_entered')} cells entered, "
                  f"{v.get('states_solved')} states in {v.get('solve_ms')} ms, update {v.get('update_ms')} ms, "
                  f"publish {v.get('publish_ms')} ms)")
        rows["1 m window move to updated map"] = (moves[0], statistics.median(moves))

        client.pub_pose.publish(client.pose(0.0, 0.0, 0.0))
        time.sleep(2.0)
        plans = []
        for k, (gx, gy) in enumerate([(10.0, 0.0), (0.0, 10.0), (7.07, 7.07), (10.0, 0.0)][:max(1, args.repeats)]):
            goal = client.pose(gx, gy, 0.0)
            sec, msg, v = measured(client, client.pub_goal, goal, goal.header.stamp, "/tracktrav/plan",
                                   "tracktrav: planner", "plans", 300)
            plans.append(sec)
            print(f"goal ({gx:g}, {gy:g}): Path of {len(msg.poses)} poses in {sec:.3f} s end to end "
                  f"({v.get('states_evaluated')} states evaluated; {v.get('plan_ms')} ms in the node, of which "
                  f"tracktrav.plan {v.get('plan_function_ms')} ms)")
        rows["goal 10 m away to Path"] = (plans[0], statistics.median(plans))

        rng = np.random.default_rng(0)
        near = pts[(np.abs(pts[:, 0]) < 3.5) & (np.abs(pts[:, 1]) < 3.5)]
        before = diag_values(client, "tracktrav: terrain")
        rss0 = None
        t1 = time.monotonic()
        for i in range(args.clouds):
            cx, cy = rng.uniform(-3.0, 3.0, 2)
            patch = near[(np.abs(near[:, 0] - cx) < 0.5) & (np.abs(near[:, 1] - cy) < 0.5)].copy()
            patch[:, 2] += rng.uniform(0.0, 0.02)
            client.pub_points.publish(H.pointcloud2(patch, "map", client.stamp()))
            if i == 50:
                rss0 = node.rss_mb()
            time.sleep(max(0.0, t1 + 0.1 * (i + 1) - time.monotonic()))
        burst = time.monotonic() - t1
        stamp = client.stamp()
        n = client.count("/tracktrav/costmap")
        client.pub_points.publish(H.pointcloud2(near, "map", stamp))
        lag, _ = latency(client, "/tracktrav/costmap", n, stamp, 300)
        time.sleep(1.5)
        after = diag_values(client, "tracktrav: terrain")
        got = int(after["clouds"]) - int(before.get("clouds", 0))
        merged = int(after["clouds_merged"]) - int(before.get("clouds_merged", 0))
        dropped = int(after["clouds_dropped"]) - int(before.get("clouds_dropped", 0))
        # the growth counts from cloud 50 (the node's buffers are full by then); fewer clouds measure none
        growth = f"grew {node.rss_mb() - rss0:+.1f} MB after cloud 50" if rss0 is not None else "growth not measured"
        print(f"{args.clouds} clouds at 10 Hz in {burst:.1f} s: {got} received, {merged} merged, {dropped} dropped as "
              f"stale; then a full-window cloud -> map in {lag:.3f} s; RSS {node.rss_mb():.0f} MB, {growth} "
              "(limit 50 MB; it needs --clouds over 50)")
        client.close()
    finally:
        status = node.stop()
    if args.prefetch > 0:
        rows[f"1 m window move, prefetch {args.prefetch:g} m"] = prefetch_moves(d, domain, args)
    # the floor under the map latencies: the solver alone on the same 25,600 states, in this process, now
    import tracktrav

    robot = tracktrav.RobotModel.load("talos")
    xs = np.arange(-20, 20) * 0.2
    yy, xx, kk = np.meshgrid(xs, xs, np.arange(16) * (2 * np.pi / 16), indexing="ij")
    states = np.column_stack([xx.ravel(), yy.ravel(), kk.ravel()])
    tracktrav.assess_many(t, robot, states[:64], method="quasistatic")  # loads the compiled solver
    t2 = time.perf_counter()
    tracktrav.assess_many(t, robot, states, method="quasistatic")
    solo = time.perf_counter() - t2
    print(f"reference: the solver alone, {len(states)} window states in this process: {solo:.3f} s "
          f"({len(states) / solo:.0f} states/s; a 1 m move's 3,200 at that rate: {3200 / (len(states) / solo):.3f} s); "
          f"load average now {os.getloadavg()[0]:.2f}")
    print_table(rows)
    print(f"node exit status {status}; log {node.log_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
