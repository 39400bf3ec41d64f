"""Side-by-side single-thread CPU of the quasi-static kernels at several source trees, printed.

Each tree runs in its own process with its own ``PYTHONPATH`` (``name=src`` arguments, the first
the base); the processes alternate (forward, then backward order, round after round) so that all
trees see the same machine load, and each figure is the median over the rounds of the smallest of
``--repeats`` runs in a process. Workload: talos on the 10 m x 10 m, 0.05 m rough DEM (5 cm
roughness) of bench/bench_quasistatic_stages.py, ``--states`` random states, one thread:

- ``solve_state``: `_kernel.solve_rows` over every state (the whole per-state kernel);
- support solve: `_start.start_pose`, `_support.support_solve` and `lift_out`;
- G: `directed_hausdorff_surface` of G's underside samples at the solved poses.

    .venv/bin/python bench/bench_kernels_sides.py base=/tmp/old/src new=src [more=...] [--rounds 4]

Each tree's numba cache is used as it is (warm it first: a cold compile is not timed, but a tree
that compiles in its first round shows it only in that process's start-up).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys

import numpy as np

CHILD = """
import json, sys, time
import numba
import numpy as np
numba.set_num_threads(1)
from tracktrav.costs.surface_distance import directed_hausdorff_surface
from tracktrav.options import AssessOptions
from tracktrav.quasistatic import _kernel as K, _start, _support as S, solver
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.terrain.surface import footprint_code, grid_of
from tracktrav.transforms import matrix_from_rpy

n, repeats = int(sys.argv[1]), int(sys.argv[2])
robot = RobotModel.load("talos")
terrain = gen.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
options = AssessOptions()
compiled = compile_robot(robot, float(options.clearance_spacing))
a, grid = compiled.arrays, grid_of(terrain)
cap = solver._vertex_capacity(compiled, terrain.resolution)
opts = solver._kernel_options(robot, options)
rng = np.random.default_rng(0)
states = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-np.pi, np.pi, n)])
nb, nf = compiled.n_bogies, compiled.n_flippers
out = (np.zeros((n, K.N_FLOAT)), np.zeros((n, nb)), np.zeros((n, nf)), np.zeros((n, nf), np.int8),
       np.zeros((n, 0, 3)), np.zeros((n, 2), np.int64), np.zeros(n, np.int64), np.zeros(n, np.int64))


@numba.njit
def support_loop(robot, grid, states, ws):
    steps = 0
    for i in range(states.shape[0]):
        x, y, yaw = states[i, 0], states[i, 1], states[i, 2]
        code, slope = footprint_code(grid, x, y, robot.reach)
        if code != 0:
            continue
        _start.start_pose(robot, grid, x, y, yaw, 0.0, ws.theta)
        _, it, nv = S.support_solve(robot, grid, x, y, yaw, slope, 60, ws, ws.theta)
        S.lift_out(robot, grid, x, y, yaw, slope, nv, ws, ws.theta, K.CONTACT_GAP)
        steps += it
    return steps


@numba.njit
def g_loop(pts, grid):
    acc = 0.0
    for t in range(pts.shape[0]):
        acc += directed_hausdorff_surface(pts[t], grid, np.inf)
    return acc


def smallest_us(fn, count):
    runs = []
    for _ in range(repeats):
        c0 = time.process_time()
        fn()
        runs.append(1e6 * (time.process_time() - c0) / count)
    return min(runs)


K.solve_rows(a, grid, states, opts, cap, 0, 20, out)
res = {"solve_state": smallest_us(lambda: K.solve_rows(a, grid, states, opts, cap, 0, n, out), n)}
ws = K.new_workspace(a, cap)
support_loop(a, grid, states[:5], ws)
res["support"] = smallest_us(lambda: support_loop(a, grid, states, ws), n)
# G's samples at the solved poses, their bogies at zero (a bogie's samples are about its pivot)
roots = np.asarray(a.under_root)
under = np.asarray(a.under_pts) + np.where(roots[:, None] >= 0, np.asarray(a.bogie_pivot)[np.maximum(roots, 0)], 0.0)
idx = np.flatnonzero(np.isfinite(out[0][:, K.Z]))[:2000]
pts = np.stack([under @ matrix_from_rpy(out[0][i, K.ROLL], out[0][i, K.PITCH], states[i, 2]).T
                + np.array([states[i, 0], states[i, 1], out[0][i, K.Z]]) for i in idx])
g_loop(pts[:2], grid)
res["G"] = smallest_us(lambda: g_loop(pts, grid), len(idx))
res["status"] = np.bincount(out[6]).tolist()
print(json.dumps(res))
"""

FIGURES = ("solve_state", "support", "G")


def run(src: str, n: int, repeats: int) -> dict:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
    res = subprocess.run([sys.executable, "-c", CHILD, str(n), str(repeats)], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", help="name=src, the first the base")
    ap.add_argument("--states", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rounds", type=int, default=4)
    args = ap.parse_args()
    sides = [t.split("=", 1) for t in args.trees]
    if any(len(s) != 2 for s in sides):
        ap.error("each tree is name=src, for example base=/tmp/old/src")
    print(f"machine: {platform.processor() or platform.machine()}, os.cpu_count()={os.cpu_count()}, one thread, "
          f"load average {os.getloadavg()[0]:.1f} (shared machine)", flush=True)
    runs: dict = {name: [] for name, _ in sides}
    for r in range(args.rounds):
        for name, src in sides if r % 2 == 0 else sides[::-1]:
            o = run(src, args.states, args.repeats)
            runs[name].append(o)
            print(f"  round {r + 1} {name:>8s}: " + ", ".join(f"{k} {o[k]:.2f} us" for k in FIGURES)
                  + f"; load {os.getloadavg()[0]:.1f}", flush=True)
    base = sides[0][0]
    med = {name: {k: float(np.median([o[k] for o in runs[name]])) for k in FIGURES} for name, _ in sides}
    print(f"\nCPU per state, one thread, {args.states} states, median over {args.rounds} rounds of the smallest of "
          f"{args.repeats} runs (ratio to {base}):")
    for name, _ in sides:
        print(f"  {name:>8s}: " + ", ".join(f"{k} {med[name][k]:.2f} us ({med[name][k] / med[base][k]:.3f})"
                                           for k in FIGURES) + f"; status counts {runs[name][-1]['status']}")


if __name__ == "__main__":
    main()
