"""Benchmark of the quasi-static stabiliser (issue 10): the figures the issue asks for, printed.

talos on a 10 m x 10 m, 0.05 m rough DEM (0.05 m roughness, 0.2 m correlation). Every figure is
the full assessment (stable pose, bogies, flippers by Algorithm 2, G, O, A) and the median of
``--repeats`` runs, wall time on this machine (its CPUs and load are printed: the machine is
shared, so the CPU time of this process is printed beside the wall time).

    .venv/bin/python bench/bench_quasistatic.py                 # a few minutes on 2 cores
    .venv/bin/python bench/bench_quasistatic.py --quick         # smaller N, for a smoke run
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time

import numpy as np

from tracktrav.maps import candidate_arcs, cost_map
from tracktrav.pipeline import assess_many
from tracktrav.quasistatic import stable_states
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen

TARGETS = {"states_per_s": 50_000, "map_s": 3.0, "arcs_ms": 10.0, "compile_s": 30.0}


def states_in(terrain, robot, n, rng, span=None):
    x0, x1, y0, y1 = terrain.bounds
    m = robot.reach + 0.2
    if span is not None:  # a central square of the given half side, so every DEM size sees the same states
        x0, x1, y0, y1 = -span, span, -span, span
    return np.column_stack([rng.uniform(x0 + m, x1 - m, n), rng.uniform(y0 + m, y1 - m, n),
                            rng.uniform(-np.pi, np.pi, n)])


def timed(fn, repeats):
    """(median wall s, median CPU s of this process, last result)."""
    walls, cpus = [], []
    out = None
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), out


COLD = """
import time, numpy as np
t0 = time.perf_counter()
from tracktrav.quasistatic import stable_states
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
stable_states(gen.plane(3.0, 0.05), RobotModel.load("talos"), np.zeros((1, 3)))
print(time.perf_counter() - t0)
"""


def cold_compile_seconds() -> float:
    """First call in a fresh process with an empty numba cache (compiles every kernel)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", COLD], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="smaller N and map, for a smoke run")
    ap.add_argument("--physics-states", type=int, default=40)
    args = ap.parse_args()
    import numba

    print(f"machine: {platform.processor() or platform.machine()}, os.cpu_count()={os.cpu_count()}, "
          f"numba threads={numba.get_num_threads()}, load average {os.getloadavg()[0]:.1f} (shared machine)")
    robot = RobotModel.load("talos")
    terrain = gen.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
    rng = np.random.default_rng(0)
    print(f"terrain: {terrain.shape[0]} x {terrain.shape[1]} cells at {terrain.resolution} m; robot talos")

    cold = cold_compile_seconds()
    print(f"compilation, cold (empty cache, fresh process): {cold:.1f} s (target <= {TARGETS['compile_s']:.0f} s: "
          f"{'met' if cold <= TARGETS['compile_s'] else 'NOT met'})")
    t0 = time.perf_counter()
    stable_states(terrain, robot, states_in(terrain, robot, 4, rng))
    print(f"first call in this process (numba cache on disk): {time.perf_counter() - t0:.1f} s")

    n_big = 10_000 if args.quick else 100_000
    st = states_in(terrain, robot, n_big, rng)
    wall, cpu, b = timed(lambda: assess_many(terrain, robot, st, method="quasistatic"), args.repeats)
    rate = n_big / wall
    print(f"\nassess_many(method='quasistatic') on {n_big} random independent states: {wall:.2f} s wall = "
          f"{rate:.0f} states/s ({1e6 * cpu / n_big:.1f} us CPU per state; mean support-solve steps "
          f"{b.steps.mean():.1f}; status {dict(zip(*np.unique(b.status, return_counts=True)))})")
    print(f"  target >= {TARGETS['states_per_s']} states/s: {'met' if rate >= TARGETS['states_per_s'] else 'NOT met'}")

    print("\ntime vs N (stable_states, contacts not kept):")
    for n in (1_000, 4_000, 16_000, 64_000)[: 3 if args.quick else 4]:
        st = states_in(terrain, robot, n, rng)
        wall, cpu, _ = timed(lambda: stable_states(terrain, robot, st, keep_contacts=False), args.repeats)
        print(f"  N={n:6d}: {wall:7.3f} s  {n / wall:9.0f} states/s  ({1e6 * cpu / n:6.1f} us CPU per state)")

    print("\ntime vs DEM size (the same 4000 states in the central 4 m x 4 m):")
    st = states_in(gen.plane(4.0, 0.05), robot, 4_000, rng, span=2.0)
    for size in (5.0, 10.0, 20.0, 40.0):
        t = gen.rough(size, 0.05, roughness=0.05, correlation_length=0.2, rng=2)
        stable_states(t, robot, st[:2])  # the terrain's tables
        wall, cpu, _ = timed(lambda: stable_states(t, robot, st, keep_contacts=False), args.repeats)
        print(f"  {size:4.0f} m ({t.shape[0]:4d} x {t.shape[1]:4d} cells): {wall:6.3f} s  {4000 / wall:8.0f} states/s")

    side = 50 if args.quick else 200
    window = terrain.window(0.0, 0.0, side * terrain.resolution / 2 + robot.reach + 3 * terrain.resolution)
    t0 = time.perf_counter()
    cmap = cost_map(window, robot, yaws=16, method="quasistatic")
    dt = time.perf_counter() - t0
    n_states = cmap.valid.size
    print(f"\ncost_map on a {window.shape[0]} x {window.shape[1]} cell window x 16 yaws ({n_states} states, "
          f"{cmap.valid.mean():.0%} valid) with the aggregated layers: {dt:.1f} s ({n_states / dt:.0f} states/s)")
    print(f"  target (200 x 200 x 16 = 640000 states) <= {TARGETS['map_s']:.0f} s: "
          f"{'met' if (n_states >= 640_000 and dt <= TARGETS['map_s']) else 'NOT met'}")

    candidate_arcs(terrain, robot, 0.0, 0.0, 0.3, arcs=15, length=2.0, step=0.05, method="quasistatic")
    wall, _, arcs = timed(lambda: candidate_arcs(terrain, robot, 0.0, 0.0, 0.3, arcs=15, length=2.0, step=0.05,
                                                 method="quasistatic"), max(args.repeats, 5))
    print(f"\ncandidate_arcs: 15 arcs of 2 m every 5 cm: {1e3 * wall:.1f} ms (target <= {TARGETS['arcs_ms']:.0f} ms: "
          f"{'met' if 1e3 * wall <= TARGETS['arcs_ms'] else 'NOT met'})")

    n_phys = args.physics_states
    st = states_in(terrain, robot, n_phys, rng)
    assess_many(terrain, robot, st[:1], method="physics", workers=1)  # compile the MuJoCo scene
    dt_p, _, pb = timed(lambda: assess_many(terrain, robot, st, method="physics", workers=2), 1)
    dt_q, _, _ = timed(lambda: assess_many(terrain, robot, st, method="quasistatic"), args.repeats)
    print(f"\nside by side on {n_phys} states: physics (MuJoCo, 2 processes) {n_phys / dt_p:.1f} states/s, "
          f"quasistatic {n_phys / dt_q:.0f} states/s (a small batch; the large-N rate above is {rate:.0f})")


if __name__ == "__main__":
    main()
