"""Algorithm 2 against MuJoCo's own collision (issue 20, section 3): the figures, printed.

For random states on 5 and 10 cm rough ground, 10, 20 and 30 cm steps, stairs and the 3 x 3 NIST
stepfield tiling (random positions near the edges, random yaws), the quasi-static rest is placed
in the physics scene (the same patch, the robot at its pose). The oracle sweeps each flipper from
its start angle in 1e-3 rad steps with MuJoCo's collision of the same hull against the height
field raised by the grazing rule's GRAZE (`tracktrav.geometry.flippers`): its first contact
is the first step that penetrates (more than MuJoCo's own precision), or the limit. Against it:

- the quasi-static Algorithm 2 (`stable_state`'s flipper angles);
- the physics' geometric Algorithm 2 (`physics.flippers.flipper_contacts`, which shares the kernel)
  from the same chassis pose;
- the physics' MuJoCo loop (`physics.articulate.articulate_by_collision`, increments then bisection
  to the tolerance) from the same pose, for reference.

Printed per terrain: states and flippers; max |first-contact angle - sweep| (deg; the sweep's own
resolution is 0.057 deg); flag disagreements (contact / at limit); max penetration of the raised
field between the start and the final angle of the flippers that turned (mm); and, apart, how
deep the flippers in contact at their start angle sit (that pose is the support solve's, whose
hull at the start angle is sampled).

    PYTHONPATH=src .venv/bin/python bench/validate_flippers.py            # 315 states, ~10 min on 2 cores
    PYTHONPATH=src .venv/bin/python bench/validate_flippers.py --per 10   # a smoke run
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _flipper_oracle import flipper_penetration  # noqa: E402
from tracktrav.options import AssessOptions  # noqa: E402
from tracktrav.physics.articulate import articulate_by_collision
from tracktrav.physics.flippers import flipper_contacts
from tracktrav.physics.scene import extract_patch, get_scene
from tracktrav.physics.settle import reset_robot
from tracktrav.quasistatic import stable_states
from tracktrav.geometry.flippers import GRAZE
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.transforms import matrix_from_rpy

STEP = 1e-3  # rad, the sweep
SHARED = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def terrains():
    """(name, terrain, sampler of (x, y) near its features)."""
    out = []
    for r in (0.05, 0.10):
        out.append((f"rough {r * 100:.0f} cm", gen.rough(6.0, 0.05, roughness=r, correlation_length=0.2, rng=21),
                    lambda rng, n: rng.uniform(-1.5, 1.5, (n, 2))))
    for hgt in (0.10, 0.20, 0.30):
        out.append((f"step {hgt * 100:.0f} cm", gen.step(6.0, 0.05, height=hgt, position=0.0),
                    lambda rng, n: np.column_stack([rng.uniform(-0.8, 0.8, n), rng.uniform(-1.5, 1.5, n)])))
    out.append(("stairs", gen.stairs(6.0, 0.05, rise=0.17, run=0.29, count=6, start=0.0),
                lambda rng, n: np.column_stack([rng.uniform(-0.8, 1.6, n), rng.uniform(-1.5, 1.5, n)])))
    dae = SHARED / "nist" / "stepfield.dae"
    if dae.exists():
        from tracktrav.terrain.io import import_terrain

        t = import_terrain(dae, 0.02, tile=(3, 3)).terrain
        x0, x1, y0, y1 = t.bounds
        m = 1.1
        out.append(("NIST stepfield 3x3", t,
                    lambda rng, n, b=(x0 + m, x1 - m, y0 + m, y1 - m): np.column_stack(
                        [rng.uniform(b[0], b[1], n), rng.uniform(b[2], b[3], n)])))
    else:
        print(f"(the NIST stepfield is not at {dae}: left out)")
    return out


def sweep(scene, start, upper, finals, tol):
    """The oracle: (first contact (n,) rad on the sweep, or NaN at the limit; the same bisected to
    1e-7 rad; max penetration over [start, final] (n,) per final angle array in ``finals``)."""
    n = len(start)
    first = np.full(n, np.nan)
    worst = [np.zeros(n) for _ in finals]
    reach_to = np.maximum.reduce([np.minimum(f, upper) for f in finals])
    done = np.zeros(n, bool)
    j = 0
    scene.model.geom_contype[:] = scene.contype_flippers
    try:
        while not done.all():
            a = np.minimum(start + j * STEP, upper)
            dep = flipper_penetration(scene, a)
            new = np.isnan(first) & (dep > tol)
            first[new] = a[new]
            for w, f in zip(worst, finals):
                inside = a <= f + 1e-12
                w[inside] = np.maximum(w[inside], dep[inside])
            past = a >= upper
            done |= (~np.isnan(first) | past) & ((a >= reach_to) | past)
            j += 1
        for w, f in zip(worst, finals):  # the final angles themselves
            w[:] = np.maximum(w, np.where(f > start, flipper_penetration(scene, np.minimum(f, upper)), 0.0))
        # the sweep's first contact bisected between its last free step and it, to 1e-7 rad
        refine = ~np.isnan(first) & (first > start)
        lo, hi = np.where(refine, first - STEP, start), np.where(refine, first, start)
        while refine.any() and np.max((hi - lo)[refine]) > 1e-7:
            mid = 0.5 * (lo + hi)
            hit = flipper_penetration(scene, np.where(refine, mid, start)) > tol
            hi = np.where(refine & hit, mid, hi)
            lo = np.where(refine & ~hit, mid, lo)
        fine = np.where(refine, hi, first)
    finally:
        scene.model.geom_contype[:] = scene.contype
    return first, fine, worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per", type=int, default=45, help="states per terrain")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, os.cpu_count()={os.cpu_count()}, load average "
          f"{os.getloadavg()[0]:.1f}; mujoco {mujoco.__version__}; GRAZE {GRAZE * 1e3:.2f} mm; sweep {STEP} rad")
    robot = RobotModel.load("talos")
    options = AssessOptions()
    tol_rad = options.flipper_tolerance
    start = np.array([f.start for f in robot.flippers])
    upper = np.array([f.limits[1] for f in robot.flippers])
    rng = np.random.default_rng(args.seed)
    rows = []
    t_all = time.perf_counter()
    for name, terrain, sample in terrains():
        xy = sample(rng, args.per)
        states = np.column_stack([xy, rng.uniform(-np.pi, np.pi, args.per)])
        batch = stable_states(terrain, robot, states, options)
        acc = {key: [] for key in ("qs_err", "qs_fine", "ph_err", "loop_err", "qs_pen", "ph_pen", "start_pen")}
        flags = {"qs": 0, "ph": 0, "loop": 0}
        n_states = n_flip = 0
        for i in range(len(states)):
            if batch.status[i] not in ("rest", "not_converged", "tipped_over"):
                continue
            x, y, yaw = states[i]
            z, roll, pitch = batch.z[i], batch.roll[i], batch.pitch[i]
            qs = np.asarray(batch.flipper_angles[i], dtype=float)
            qs_contact = np.asarray(batch.flipper_flag[i]) == 1
            # the physics' geometric Algorithm 2 from the same chassis pose
            R = matrix_from_rpy(roll, pitch, yaw)
            found = flipper_contacts(terrain, robot, R, np.array([x, y, z]), np.asarray(batch.bogie_angles[i]),
                                     tol_rad, 0.0)
            if found is None:
                continue
            ph, ph_flags = found
            ph_contact = ph_flags == 1
            patch = extract_patch(terrain, robot, x, y, options.patch_margin)
            h = patch.heights_local
            scene = get_scene(robot, h.shape[0], terrain.resolution, float(h.max()) + 4 * GRAZE, options.timestep,
                              options.friction)
            xl, yl, zl = np.array([x, y, z]) - patch.frame.offset
            reset_robot(scene, robot, xl, yl, zl, roll, pitch, yaw, batch.bogie_angles[i])
            tol = float(scene.model.opt.ccd_tolerance + 2 * 2.0 ** -24 * (scene.z_scale + robot.reach))
            scene.load_patch(h)
            start_depth = flipper_penetration(scene, start)
            # the MuJoCo loop (it raises the field itself)
            q_save = scene.data.qpos.copy()
            loop = articulate_by_collision(scene, robot, tol_rad)
            scene.data.qpos[:] = q_save
            scene.load_patch(h + GRAZE)
            first, fine, (qs_worst, ph_worst) = sweep(scene, start, upper, [qs, ph], tol)
            mj_contact = ~np.isnan(first)
            mj_angle = np.where(mj_contact, first, upper)
            n_states += 1
            n_flip += len(start)
            acc["qs_err"].append(np.abs(qs - mj_angle))
            acc["qs_fine"].append(np.abs(qs - np.where(mj_contact, fine, upper)))
            acc["ph_err"].append(np.abs(ph - mj_angle))
            acc["loop_err"].append(np.abs(qs - loop.angles))
            flags["qs"] += int(np.sum(qs_contact != mj_contact))
            flags["ph"] += int(np.sum(ph_contact != mj_contact))
            flags["loop"] += int(np.sum(qs_contact != loop.in_contact))
            acc["qs_pen"].append(np.where(qs > start, qs_worst, 0.0))
            acc["ph_pen"].append(np.where(ph > start, ph_worst, 0.0))
            acc["start_pen"].append(np.where(qs_contact & (qs <= start), start_depth, 0.0))
        mx = {k: (float(np.max(np.concatenate(v))) if v else float("nan")) for k, v in acc.items()}
        rows.append((name, n_states, n_flip, mx, flags))
        print(f"  {name}: {n_states} states ({time.perf_counter() - t_all:.0f} s so far)", file=sys.stderr)
    print("\n| terrain | states | flippers | QS: max abs(angle - sweep) deg (bisected sweep) | QS: flags differ | QS: max "
          "penetration, start to final, mm | physics geometric: max abs(angle - sweep) deg | physics: flags differ "
          "| physics: max penetration mm | QS vs MuJoCo loop: max abs deg, flags differ | support solve: deepest "
          "flipper in contact at its start, mm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    tot = dict(states=0, flips=0)
    keys = ("qs_err", "qs_fine", "ph_err", "loop_err", "qs_pen", "ph_pen", "start_pen")
    worst_all = dict.fromkeys(keys, 0.0)
    flags_all = {"qs": 0, "ph": 0, "loop": 0}
    for name, ns, nfl, mx, fl in rows:
        tot["states"] += ns
        tot["flips"] += nfl
        for k in keys:
            if np.isfinite(mx[k]):
                worst_all[k] = max(worst_all[k], mx[k])
        for k in flags_all:
            flags_all[k] += fl[k]
        print(f"| {name} | {ns} | {nfl} | {np.degrees(mx['qs_err']):.3f} ({np.degrees(mx['qs_fine']):.5f}) | "
              f"{fl['qs']} | {mx['qs_pen'] * 1e3:.4f} | "
              f"{np.degrees(mx['ph_err']):.3f} | {fl['ph']} | {mx['ph_pen'] * 1e3:.4f} | "
              f"{np.degrees(mx['loop_err']):.3f}, {fl['loop']} | {mx['start_pen'] * 1e3:.2f} |")
    w = worst_all
    print(f"| all | {tot['states']} | {tot['flips']} | {np.degrees(w['qs_err']):.3f} ({np.degrees(w['qs_fine']):.5f}) | "
          f"{flags_all['qs']} | "
          f"{w['qs_pen'] * 1e3:.4f} | {np.degrees(w['ph_err']):.3f} | {flags_all['ph']} | {w['ph_pen'] * 1e3:.4f} | "
          f"{np.degrees(w['loop_err']):.3f}, {flags_all['loop']} | {w['start_pen'] * 1e3:.2f} |")
    print(f"\ntargets: angle <= 0.5 deg: QS {'met' if np.degrees(w['qs_err']) <= 0.5 else 'NOT met'}, physics "
          f"{'met' if np.degrees(w['ph_err']) <= 0.5 else 'NOT met'}; flags identical: QS "
          f"{'met' if flags_all['qs'] == 0 else 'NOT met'}, physics {'met' if flags_all['ph'] == 0 else 'NOT met'}; "
          f"penetration start to final within MuJoCo's precision (about 1e-3 mm): QS {w['qs_pen'] * 1e3:.4f} mm, "
          f"physics {w['ph_pen'] * 1e3:.4f} mm; {time.perf_counter() - t_all:.0f} s")


if __name__ == "__main__":
    main()
