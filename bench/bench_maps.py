"""Time of a quasi-static cost map: N x N cells x Y yaws (default 200 x 200 x 16 = 640,000 states).

talos on a 0.05 m rough DEM (5 cm roughness, 0.2 m correlation), sized so that the robot fits on
exactly N x N cells. Prints each run, the median of the runs, states per second, the share of the
time spent in `assess_many` itself (the maps layer's own overhead is the rest) and the machine.
Target (issue 3): the 640,000-state map in <= 5 s.

    python bench/bench_maps.py [--cells 200] [--yaws 16] [--repeats 3] [--scaling] [--overhead]

--overhead times the maps layer alone on the full map: the stabiliser is replaced by one that
returns a filled batch at once (building the states, storing the layers, the summaries over yaw).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

import tracktrav
from tracktrav.maps import cost_map, map_grid
from tracktrav.maps.grid import margin_cells, yaw_headings
from tracktrav.terrain import generators


def terrain_for(cells: int, robot, options, resolution=0.05):
    half = margin_cells(generators.plane(1.0, resolution), robot, options)
    side = (cells - 1 + 2 * half) * resolution
    return generators.rough(side, resolution, roughness=0.05, correlation_length=0.2, rng=0)


def timed_map(terrain, robot, yaws, method):
    t0 = time.perf_counter()
    cm = cost_map(terrain, robot, yaws=yaws, method=method)
    return time.perf_counter() - t0, cm


def null_batch(terrain, robot, states, *, method, options, workers):
    """A stabiliser that answers at once: every state valid, constant costs (for --overhead).

    It returns only the fields the maps layer reads, so the time is the maps layer's own."""
    from types import SimpleNamespace

    n = len(states)
    const = np.full(n, 0.1)
    return SimpleNamespace(valid=np.ones(n, bool), reason=[""] * n, z=const, roll=const, pitch=const, G=const,
                           O=const, A=const, flipper_angles=np.zeros((n, robot.n_flippers)))


def overhead(cells, yaws, repeats, robot, options):
    from tracktrav.maps import costmap

    terrain = terrain_for(cells, robot, options)
    real = costmap.assess_many
    costmap.assess_many = null_batch  # the map's one call of the pipeline
    try:
        runs = [timed_map(terrain, robot, yaws, "quasistatic")[0] for _ in range(repeats)]
    finally:
        costmap.assess_many = real
    n = cells * cells * yaws
    print(f"maps layer alone (null stabiliser), {cells} x {cells} x {yaws} = {n} states: runs "
          f"{', '.join(f'{s:.2f}' for s in runs)} s; median {statistics.median(runs):.2f} s")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", type=int, default=200, help="map side in cells where the robot fits")
    parser.add_argument("--yaws", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--method", default="quasistatic")
    parser.add_argument("--scaling", action="store_true", help="also time maps of 1/8, 1/4, 1/2 the cells")
    parser.add_argument("--overhead", action="store_true", help="only time the maps layer with a null stabiliser")
    args = parser.parse_args()
    robot = tracktrav.RobotModel.load("talos")
    options = tracktrav.AssessOptions()
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?",) * 3
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load average {load[0]:.2f} at start; numba threads {os.environ.get('NUMBA_NUM_THREADS', 'default')}")
    if args.overhead:
        overhead(args.cells, args.yaws, args.repeats, robot, options)
        return
    cost_map(terrain_for(4, robot, options), robot, yaws=2, method=args.method)  # compile / warm up

    sizes = [args.cells]
    if args.scaling:
        sizes = sorted({max(2, args.cells // d) for d in (8, 4, 2)}) + [args.cells]
    for cells in sizes:
        terrain = terrain_for(cells, robot, options)
        grid = map_grid(terrain, robot, 1, options)
        n_states = int(grid.fits.sum()) * args.yaws
        assert grid.fits.sum() == cells * cells
        runs = []
        for _ in range(args.repeats):
            seconds, cm = timed_map(terrain, robot, args.yaws, args.method)
            runs.append(seconds)
        med = statistics.median(runs)
        # the stabiliser alone on the same states (one call), to show the maps layer's overhead
        states = grid.states(grid.rows_fit[0], grid.rows_fit[1] + 1, yaw_headings(args.yaws))
        t0 = time.perf_counter()
        tracktrav.assess_many(terrain, robot, states, method=args.method)
        raw = time.perf_counter() - t0
        valid = float(cm.rest[:, cm.fits].mean())
        print(f"{cells} x {cells} cells x {args.yaws} yaws = {n_states} states on a {terrain.shape[0]} x "
              f"{terrain.shape[1]} DEM ({args.method}): runs {', '.join(f'{s:.2f}' for s in runs)} s; "
              f"median {med:.2f} s = {n_states / med:,.0f} states/s; assess_many alone {raw:.2f} s "
              f"({100 * raw / med:.0f}% of the map); valid {100 * valid:.1f}%")
    if args.cells == 200 and args.yaws == 16:
        verdict = "met" if med <= 5.0 else "NOT met"
        print(f"target: 640,000-state map in <= 5 s: {verdict} (median {med:.2f} s)")


if __name__ == "__main__":
    main()
