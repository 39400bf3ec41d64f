"""Benchmark of the three costs (G, O, A) at the robot's scale. Prints medians; never a test.

G: the `talos` underside sampled at 2 cm (`underside_samples(load_robot("talos"), 0.02)`) placed at
random poses (track bottom on the highest cell under the footprint, small roll and pitch) on a 10 m x 10 m, 0.05 m DEM with 5 cm roughness (target: <= 0.05 ms per state).
O: eq. 2 on one state and vectorised over 1e6 states. A: a dozen contacts around the footprint.

Run:  .venv/bin/python bench/bench_costs.py [--states 200] [--runs 7]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from tracktrav.costs import (angle_stability, directed_hausdorff_grid, directed_hausdorff_surface, ground_clearance,
                             orientation_cost)
from tracktrav.costs.stability import angle_stability_kernel
from tracktrav.robot.geometry import underside_samples
from tracktrav.robot.loading import load_robot
from tracktrav.terrain import generators
from tracktrav.terrain.surface import grid_of
from tracktrav.transforms import matrix_from_rpy


def _median_ms(fn, items, runs):
    """Median over ``runs`` of the median per-call time of ``fn(item)`` over ``items``, milliseconds."""
    per_run = []
    for _ in range(runs):
        times = []
        for item in items:
            t0 = time.perf_counter()
            fn(item)
            times.append(time.perf_counter() - t0)
        per_run.append(np.median(times))
    return 1e3 * float(np.median(per_run)), 1e3 * float(np.min(per_run)), 1e3 * float(np.max(per_run))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=200)
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}; medians of {args.runs} runs over {args.states} states")

    rng = np.random.default_rng(0)
    terrain = generators.rough(10.0, 0.05, roughness=0.05, rng=rng)
    robot = load_robot("talos")
    samples, _ = underside_samples(robot, 0.02)
    states = []
    for _ in range(args.states):
        x, y, yaw = rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(-np.pi, np.pi)
        roll, pitch = rng.normal(0, 0.05, 2)
        R = matrix_from_rpy(roll, pitch, yaw)
        local = terrain.crop(x, y, 0.45)
        z = np.nanmax(local.heights) + 0.07  # track bottom on the highest cell under the footprint
        world = samples @ R.T + np.array([x, y, z])
        corners = np.array([[sx * 0.3, sy * 0.27, 0.0] for sx in (-1, 0, 1) for sy in (-1, 1)]
                           + [[sx * 0.6, sy * 0.27, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        contacts = corners @ R.T + np.array([x, y, 0.0])
        contacts[:, 2] = terrain.height_at(contacts[:, 0], contacts[:, 1])
        states.append(dict(world=world, vicinity=local, contacts=contacts, com=np.array([x, y, z + 0.05]),
                           roll=roll, pitch=pitch))

    # compile (numba caches to disk; the first run of a fresh checkout compiles)
    s0 = states[0]
    ground_clearance(s0["world"], s0["vicinity"])
    ground_clearance(s0["world"], s0["vicinity"], m_vic="cells")
    angle_stability(s0["contacts"], s0["com"])
    print(f"G: {len(samples)} underside points, DEM {terrain.shape[0]} x {terrain.shape[1]} at 0.05 m, "
          f"roughness 0.05 m")

    grid = grid_of(terrain)
    rows = [
        ("G surface kernel, whole 10 m map", lambda s: directed_hausdorff_surface(s["world"], grid)),
        ("G cells kernel, whole 10 m map", lambda s: directed_hausdorff_grid(s["world"], grid)),
        ("G ground_clearance() (surface), 0.9 m crop", lambda s: ground_clearance(s["world"], s["vicinity"])),
        ("G ground_clearance(m_vic='cells'), 0.9 m crop",
         lambda s: ground_clearance(s["world"], s["vicinity"], m_vic="cells")),
        ("O orientation_cost(), one state", lambda s: orientation_cost(s["roll"], s["pitch"], 0.01)),
        ("A angle_stability(), 10 contacts", lambda s: angle_stability(s["contacts"], s["com"])),
    ]
    out_a, out_i = np.empty(16), np.empty(16, np.int64)
    rows.append(("A angle_stability_kernel(), 10 contacts",
                 lambda s: angle_stability_kernel(s["contacts"], 10, s["com"], out_a, out_i)))
    for name, fn in rows:
        med, lo, hi = _median_ms(fn, states, args.runs)
        print(f"  {name:42s} median {med:8.4f} ms  (runs {lo:.4f} .. {hi:.4f})")
    for m_vic in ("surface", "cells"):
        g = np.array([ground_clearance(s["world"], s["vicinity"], m_vic=m_vic) for s in states])
        print(f"  G values ({m_vic}): median {np.median(g):.4f} m, range {g.min():.4f} .. {g.max():.4f}")

    n = 1_000_000
    r, p, y = rng.normal(0, 0.2, (3, n))
    times = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        orientation_cost(r, p, y)
        times.append(time.perf_counter() - t0)
    print(f"  O vectorised over {n} states: median {1e3 * np.median(times):.1f} ms "
          f"({1e9 * np.median(times) / n:.1f} ns per state)")
    target = "met" if _median_ms(rows[2][1], states, args.runs)[0] <= 0.05 else "NOT met"
    print(f"target G (ground_clearance, default surface) <= 0.05 ms: {target}")


if __name__ == "__main__":
    main()
