"""Benchmark of the quasi-static stabiliser (issue 3): throughput, scaling with N and DEM size,
and the physics pipeline side by side in the same run.

talos on a 10 m x 10 m, 0.05 m rough DEM (0.05 m roughness, 0.2 m correlation). Every figure is
the full assessment (stable pose, bogies, flippers by Algorithm 2, contacts, G, O, A) and the
median of ``--repeats`` runs; compile time is reported apart (numba caches it on disk).

    .venv/bin/python bench/bench_quasistatic.py                 # about 3 minutes on 2 cores
    .venv/bin/python bench/bench_quasistatic.py --map-states 640000   # the full 200 x 200 x 16 map
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from tracktrav.pipeline import assess_many
from tracktrav.quasistatic import assess_batch
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen


def states_in(terrain, robot, n, rng, span=None):
    x0, x1, y0, y1 = terrain.bounds
    m = robot.reach + 0.2
    if span is not None:  # a central square of the given half side, so every DEM size sees the same states
        x0, x1, y0, y1 = -span, span, -span, span
    return np.column_stack([rng.uniform(x0 + m, x1 - m, n), rng.uniform(y0 + m, y1 - m, n),
                            rng.uniform(-np.pi, np.pi, n)])


def timed(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--map-states", type=int, default=64_000,
                    help="states of the map-sized batch (the issue's map is 640000; default a tenth, extrapolated)")
    ap.add_argument("--physics-states", type=int, default=50)
    args = ap.parse_args()
    import numba

    print(f"machine: {platform.processor() or platform.machine()}, os.cpu_count()={os.cpu_count()}, "
          f"numba threads={numba.get_num_threads()}, load average {os.getloadavg()[0]:.1f} (shared machine)")
    robot = RobotModel.load("talos")
    terrain = gen.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
    rng = np.random.default_rng(0)
    print(f"terrain: {terrain.shape[0]} x {terrain.shape[1]} cells at {terrain.resolution} m; robot talos")

    t0 = time.perf_counter()
    for sampling in ("fine", "coarse"):
        assess_batch(terrain, robot, states_in(terrain, robot, 4, rng), sampling=sampling)
    print(f"first call (compile or load the numba cache): {time.perf_counter() - t0:.1f} s")

    print("\nthroughput vs N (full assessment, keep_contacts=False):")
    rates = {}
    for sampling in ("coarse", "fine"):
        for n in (1_000, 4_000, 16_000):
            st = states_in(terrain, robot, n, rng)
            dt, b = timed(lambda: assess_batch(terrain, robot, st, sampling=sampling, keep_contacts=False),
                          args.repeats)
            rates[(sampling, n)] = n / dt
            print(f"  {sampling:6s} N={n:6d}: {dt:7.3f} s  {n / dt:9.0f} states/s  ({1e6 * dt / n:6.1f} us/state; "
                  f"median LM iterations {np.median(b.steps):.0f}, converged {b.converged.mean():.1%})")
    st = states_in(terrain, robot, 4_000, rng)
    dt, _ = timed(lambda: assess_batch(terrain, robot, st, keep_contacts=True), args.repeats)
    print(f"  coarse N=  4000 with contacts kept (the default call): {4000 / dt:9.0f} states/s")

    print("\ntime vs DEM size (same 4000 states in the central 4 m x 4 m):")
    st = states_in(gen.plane(4.0, 0.05), robot, 4_000, rng, span=2.0)
    for size in (5.0, 10.0, 20.0, 40.0):
        t = gen.rough(size, 0.05, roughness=0.05, correlation_length=0.2, rng=2)
        assess_batch(t, robot, st[:2])  # terrain tables
        dt, _ = timed(lambda: assess_batch(t, robot, st, keep_contacts=False), args.repeats)
        print(f"  {size:4.0f} m ({t.shape[0]:4d} x {t.shape[1]:4d} cells): {dt:6.3f} s  {4000 / dt:8.0f} states/s")

    n_map = args.map_states
    st = states_in(terrain, robot, n_map, rng)
    t0 = time.perf_counter()
    assess_batch(terrain, robot, st, sampling="coarse", keep_contacts=False)
    dt = time.perf_counter() - t0
    extra = "" if n_map == 640_000 else f"; 640000 states extrapolated linearly: {dt * 640_000 / n_map:.0f} s"
    print(f"\nmap-sized batch, coarse sampling: {n_map} states in {dt:.1f} s ({n_map / dt:.0f} states/s){extra}")

    n_phys = args.physics_states
    st = states_in(terrain, robot, n_phys, rng)
    assess_many(terrain, robot, st[:1], method="physics", workers=1)  # compile the MuJoCo scene
    dt_p, pb = timed(lambda: assess_many(terrain, robot, st, method="physics", workers=2), 1)
    dt_q, _ = timed(lambda: assess_batch(terrain, robot, st), args.repeats)
    phys_rate = n_phys / dt_p
    print(f"\nphysics (MuJoCo, 2 worker processes): {n_phys} states in {dt_p:.1f} s = {phys_rate:.1f} states/s "
          f"({pb.valid.sum()} valid)")
    best = max(rates.values())
    print(f"quasistatic / physics states per second: fine N=16000 {rates[('fine', 16_000)] / phys_rate:.0f}x, "
          f"coarse N=16000 {rates[('coarse', 16_000)] / phys_rate:.0f}x (best {best:.0f} states/s)")
    print(f"targets: >= 200000 states/s -> {'met' if best >= 200_000 else 'NOT met'}; >= 1000x physics -> "
          f"{'met' if best / phys_rate >= 1000 else 'NOT met'}")


if __name__ == "__main__":
    main()
