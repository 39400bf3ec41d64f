"""Where the quasi-static solver's time goes, stage by stage (issue 10), printed.

talos on the benchmark's 10 m x 10 m, 0.05 m rough DEM (0.05 m roughness), random states, one
thread. Each stage is timed inside compiled loops over the same states (CPU time of this process,
the smallest of ``--repeats`` runs: the machine is shared, and the smallest is the least
disturbed): the whole `solve_state`; the support solve with its start and `lift_out`; Algorithm 2
(every flipper's first contact from the final chassis pose, repeated on top of the solve); G;
contacts, centre of mass and A; the equilibrium test (`_equilibrium`, issue 20) with the robot's
friction, and how often it needs its second LP over all contacts. The support solve's counts (QP steps, near samples and vertices,
vertices gathered) come from its own returns and workspace.

    .venv/bin/python bench/bench_quasistatic_stages.py [--states 4000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time

import numba
import numpy as np

from tracktrav.options import AssessOptions
from tracktrav.quasistatic import _kernel as K
from tracktrav.quasistatic import _kinematics, _start
from tracktrav.quasistatic import _support as S
from tracktrav.quasistatic import solver
from tracktrav.quasistatic._equilibrium import EDGES, equilibrium, held_by, start_com, support_contacts
from tracktrav.geometry.flippers import first_contact, flipper_frame
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.terrain.surface import footprint_code, grid_of

ONLY_SUPPORT, WITH_FLIPPERS, WITH_G, WITH_CONTACTS, WITH_EQUILIBRIUM = range(5)


@numba.njit
def _stages(robot, grid, states, ws, upto, counts, mu, count=True):
    """The support solve and lift of every state, then the later stages up to ``upto`` on top;
    ``count`` False leaves out the equilibrium's counting (the second LP run only to count it),
    so that the equilibrium stage is timed alone."""
    theta = ws.theta
    nf = robot.flip_start.shape[0]
    out_flip = np.zeros(nf)
    hits = np.zeros((nf, 4))
    acc = 0.0
    for i in range(states.shape[0]):
        x, y, yaw = states[i, 0], states[i, 1], states[i, 2]
        code, slope = footprint_code(grid, x, y, robot.reach)
        if code != 0:
            continue
        _start.start_pose(robot, grid, x, y, yaw, 0.0, theta)
        status, steps, nv = S.support_solve(robot, grid, x, y, yaw, slope, 60, ws, theta)
        S.lift_out(robot, grid, x, y, yaw, slope, nv, ws, theta, K.CONTACT_GAP)
        counts[i, 0], counts[i, 1], counts[i, 2], counts[i, 3] = steps, nv, ws.n_near[0], ws.n_near[1]
        if upto >= WITH_FLIPPERS:
            for k in range(nf):
                flipper_frame(robot, k, ws.R, ws.T, ws.cq, ws.sq, ws.Af, ws.cf)
                out_flip[k], _, _ = first_contact(robot, grid, k, slope, ws.Af, ws.cf, ws.vertex, ws.corner_at,
                                                  ws.corner_reach)
        if upto >= WITH_G:
            for j in range(robot.under_pts.shape[0]):
                _kinematics.to_base(robot.under_pts[j], robot.under_root[j], robot.bogie_pivot, ws.cq, ws.sq, ws.pb)
                for r in range(3):
                    ws.under[j, r] = ws.T[r] + ws.R[r, 0] * ws.pb[0] + ws.R[r, 1] * ws.pb[1] + ws.R[r, 2] * ws.pb[2]
            acc += K.directed_hausdorff_surface(ws.under, grid, math.inf)
        if upto >= WITH_CONTACTS:
            com, nc = K._contacts_and_com(robot, grid, nv, ws, out_flip, hits)
            a_cost, _ = K.angle_stability_kernel(ws.cand, nc, com, ws.angles, ws.hull_index)
            acc += a_cost
            if upto >= WITH_EQUILIBRIUM and a_cost <= 1.0 and status == 0:
                held, _, force, _ = equilibrium(robot, ws, theta, nv, mu)
                acc += force
                if count:
                    n_sup = support_contacts(robot, ws, nv)
                    res, _, _ = held_by(robot, ws, theta, start_com(robot, ws), n_sup, mu, 2)
                    counts[i, 4] = 1.0  # tested
                    counts[i, 5] = 1.0 if res > 1e-6 else 0.0  # needed the second LP
                    counts[i, 6] = 0.0 if held else 1.0  # slides
    return acc


@numba.njit
def _whole(robot, grid, states, opts, ws, out_f, out_bogie, out_flip, out_flag, contacts):
    for i in range(states.shape[0]):
        K.solve_state(robot, grid, (states[i, 0], states[i, 1], states[i, 2]), opts, ws,
                      (out_f[i], out_bogie[i], out_flip[i], out_flag[i], contacts[i]))


def _cpu_us(fn, n, repeats):
    runs = []
    for _ in range(repeats):
        c0 = time.process_time()
        fn()
        runs.append(time.process_time() - c0)
    return 1e6 * min(runs) / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=4000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    numba.set_num_threads(1)
    print(f"machine: {platform.processor() or platform.machine()}, os.cpu_count()={os.cpu_count()}, one thread, "
          f"load average {os.getloadavg()[0]:.1f} (shared machine)")
    robot = RobotModel.load("talos")
    terrain = gen.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
    options = AssessOptions()
    compiled = compile_robot(robot, float(options.clearance_spacing))
    a, grid = compiled.arrays, grid_of(terrain)
    cap = solver._vertex_capacity(compiled, terrain.resolution)
    opts = solver._kernel_options(robot, options)
    n = args.states
    rng = np.random.default_rng(0)
    states = np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n), rng.uniform(-np.pi, np.pi, n)])
    ws = K.new_workspace(a, cap)
    nb, nf = compiled.n_bogies, compiled.n_flippers
    outs = (np.zeros((n, K.N_FLOAT)), np.zeros((n, nb)), np.zeros((n, nf)), np.zeros((n, nf), np.int8),
            np.zeros((n, 0, 3)))
    counts = np.zeros((n, 7))
    mu = float(opts[K.OPT_FRICTION])
    for upto in range(5):  # compile
        _stages(a, grid, states[:2], ws, upto, counts, mu)
    _stages(a, grid, states[:2], ws, WITH_EQUILIBRIUM, counts, mu, False)
    _whole(a, grid, states[:2], opts, ws, *(o[:2] for o in outs))

    whole = _cpu_us(lambda: _whole(a, grid, states, opts, ws, *outs), n, args.repeats)
    cum = [_cpu_us(lambda u=u: _stages(a, grid, states, ws, u, counts, mu), n, args.repeats) for u in range(4)]
    # the equilibrium stage alone: its timed run leaves out the counting LP (run once, below)
    cum_eq = _cpu_us(lambda: _stages(a, grid, states, ws, WITH_EQUILIBRIUM, counts, mu, False), n, args.repeats)
    _stages(a, grid, states, ws, WITH_EQUILIBRIUM, counts, mu)
    print(f"talos, {terrain.shape[0]} x {terrain.shape[1]} cells at {terrain.resolution} m, {n} random states; "
          f"pose-solve samples {a.pts.shape[0]}, G's underside samples {a.under_pts.shape[0]}, "
          f"flipper hull corners {np.diff(a.flip_vidx).tolist()}")
    print(f"\nCPU per state, one thread: whole solve_state {whole:.1f} us")
    stages = [("support solve (start, QP steps, lift_out)", cum[0]), (f"Algorithm 2 ({nf} flippers)", cum[1] - cum[0]),
              (f"G ({a.under_pts.shape[0]} underside samples)", cum[2] - cum[1]),
              ("contacts, centre of mass, A", cum[3] - cum[2]),
              (f"equilibrium (friction {mu:g}, {EDGES}-edge cones)", cum_eq - cum[3])]
    for label, us in stages:
        print(f"  {label:44s} {us:6.1f} us")
    tested = counts[:, 4] > 0
    print(f"\nequilibrium: tested {tested.sum()} states (rests before the test); second LP over all contacts on "
          f"{counts[tested, 5].mean():.1%} of them; slides {counts[tested, 6].mean():.1%}")
    steps, nv, near_s, near_v = counts[:, :4].mean(axis=0)
    print(f"\nsupport solve: {steps:.2f} QP steps per state (median {np.median(counts[:, 0]):.0f}, p90 "
          f"{np.percentile(counts[:, 0], 90):.0f}); {nv:.0f} terrain vertices gathered; near lists at the end "
          f"{near_s:.0f} samples, {near_v:.0f} vertices")
    print(f"target: 50,000 states/s on 2 cores = {2e6 / 50_000:.0f} us of CPU per state")


if __name__ == "__main__":
    main()
