"""Where quasi-static and physics disagree on the status: what holds there, and what each lever of
issue 20 gives.

Reads the per-state rows of `bench/validate_quasistatic.py` (docs/quasistatic-validation.csv),
rebuilds the same terrains and states, and for the states whose status the two methods disagree on
(one calls it a rest, the other does not) measures:

* **physics from the quasi-static pose** (`AssessOptions(overlay="quasistatic")`): MuJoCo started
  where the quasi-static solve ends, not dropped from the best-fit plane. A rest there means the
  quasi-static pose is an equilibrium of the physics scene itself; the default physics run (the
  reference of the validation) then reached another one on its way down.
* **option (a), following the motion**, a prototype measured against option (b) (hand-over, built):
  states that slide walk down the reduced potential U*(x, y, yaw) (U minimised over z, roll, pitch
  and bogies by the solver itself; its gradient by central differences of 4 mm, 4 mm / L in yaw)
  in steps of `--step` until the contacts hold the pose, it tips, or it has moved 0.3 m.

Writes docs/quasistatic-disagreements.md.

    .venv/bin/python bench/validate_disagreements.py [--step 0.01]
"""

from __future__ import annotations

import argparse
import csv
import itertools
import os
import platform
import time
from collections import Counter

import numpy as np

import validate_quasistatic as V
from tracktrav.options import AssessOptions
from tracktrav.pipeline import assess_many
from tracktrav.quasistatic.solver import stable_states
from tracktrav.robot.model import RobotModel

CSV = V.ROOT / "docs" / "quasistatic-validation.csv"
OUT = V.ROOT / "docs" / "quasistatic-disagreements.md"
#: the finite-difference step of U*'s gradient (m; in yaw this over the half-diagonal L)
H = 0.004
#: a state still sliding after this walk (m) is called sliding
MAX_WALK = 0.3


def suite_rows():
    """Yield (label, terrain, states, robot, rows): the validation's terrains with their stored rows."""
    rows = list(csv.DictReader(open(CSV, newline="")))
    stored = {_key(r["terrain"], r["x"], r["y"], r["yaw_deg"]): r for r in rows}
    robots = {"talos": RobotModel.load("talos"), "talos_mast": RobotModel.load(V.MAST)}
    old = ((f, lab, t, st, "talos") for f, lab, t, st in V.suite(robots["talos"], False))
    for _, label, terrain, states, key in itertools.chain(old, V.suite_new(False, False), V.suite_new(False, True)):
        yield label, terrain, states, robots[key], [stored.get(_key(label, s[0], s[1], np.degrees(s[2])))
                                                     for s in states]


def _key(label, x, y, yaw_deg):
    """A state's identity across the CSV and the rebuilt suite (planes put every state at x = y = 0)."""
    return label, round(float(x), 6), round(float(y), 6), round(float(yaw_deg), 4)


def reduced_potential(terrain, robot, states):
    """U*/(m g) (m): the height of the centre of mass of the quasi-static solve at each state."""
    return stable_states(terrain, robot, states, keep_contacts=False).com[:, 2]


def follow(terrain, robot, states, step):
    """Option (a) prototype: walk each state down U* until held. Returns (final states, status)."""
    half_diag = 0.5 * float(np.hypot(robot.chassis.size[0], robot.chassis.size[1]))
    s = states.copy()
    status = np.array(["slides"] * len(s), dtype=object)
    active = np.ones(len(s), bool)
    e = np.array([[H, 0, 0], [-H, 0, 0], [0, H, 0], [0, -H, 0], [0, 0, H / half_diag], [0, 0, -H / half_diag]])
    for _ in range(int(round(MAX_WALK / step)) + 1):
        idx = np.nonzero(active)[0]
        if not len(idx):
            break
        u = reduced_potential(terrain, robot, (s[idx, None, :] + e[None]).reshape(-1, 3)).reshape(-1, 6)
        grad = np.column_stack([u[:, 0] - u[:, 1], u[:, 2] - u[:, 3], u[:, 4] - u[:, 5]]) / (2 * H)
        norm = np.linalg.norm(grad, axis=1)
        flat = ~np.isfinite(norm) | (norm < 1e-9)
        status[idx[flat]] = "stuck"  # off the map, or U* flat: no direction to follow
        active[idx[flat]] = False
        idx, grad, norm = idx[~flat], grad[~flat], norm[~flat]
        d = -grad / norm[:, None] * step
        d[:, 2] /= half_diag
        s[idx] += d
        b = stable_states(terrain, robot, s[idx], keep_contacts=False)
        for k, i in enumerate(idx):
            if b.status[k] != "slides":
                status[i], active[i] = b.status[k], False
    return s, status


def moved_class(status, start, end):
    """A rest more than `MOVED_M` / `MOVED_DEG` from the prescribed state is "rest_moved", as in physics."""
    far = np.hypot(*(end[:2] - start[:2])) > V.MOVED_M or abs(np.degrees(end[2] - start[2])) > V.MOVED_DEG
    return "rest_moved" if status == "rest" and far else status


def table(counter, rows_key, cols):
    keys = sorted({k[0] for k in counter}, key=lambda s: (s not in V.QS_CLASSES, s))
    out = [f"| {rows_key} | " + " | ".join(cols) + " | total |", "|---" * (len(cols) + 2) + "|"]
    for k in keys:
        vals = [counter.get((k, c), 0) for c in cols]
        out.append(f"| {k} | " + " | ".join(str(v) for v in vals) + f" | {sum(vals)} |")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=0.01, help="option (a)'s step along -grad U*, m")
    args = ap.parse_args()
    t0 = time.perf_counter()
    from_qs, follows, handed = Counter(), Counter(), Counter()
    n_mismatch = n_slides = 0
    for label, terrain, states, robot, rows in suite_rows():
        clear = np.array([r is not None and r["ambiguous"] != "True" for r in rows])
        qs = np.array([r["qs_status"] if r else "" for r in rows])
        phys = np.array([r["phys_status"] if r else "" for r in rows])
        mismatch = clear & ((qs == "rest") != (phys == "rest"))
        if mismatch.any():
            h = assess_many(terrain, robot, states[mismatch], method="physics", workers=2,
                            options=AssessOptions(overlay="quasistatic"))
            for k, i in enumerate(np.nonzero(mismatch)[0]):
                from_qs[(f"{qs[i]} / {phys[i]}", V.physics_class(h, k))] += 1
            n_mismatch += int(mismatch.sum())
        slides = clear & (qs == "slides")
        if slides.any():
            end, status = follow(terrain, robot, states[slides], args.step)
            for k, i in enumerate(np.nonzero(slides)[0]):
                follows[(phys[i], moved_class(status[k], states[i], end[k]))] += 1
                handed[(phys[i], rows[i]["handed_status"])] += 1
            n_slides += int(slides.sum())
        print(f"{label:32s} mismatched {int(mismatch.sum()):3d}  sliding {int(slides.sum()):3d}", flush=True)
    seconds = time.perf_counter() - t0
    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}"
    cols = list(V.PHYS_CLASSES)
    lines = [
        "# Where quasi-static and physics disagree on the status",
        "",
        f"Generated by `python bench/validate_disagreements.py --step {args.step}` from the rows of "
        f"`docs/quasistatic-validation.csv` (unambiguous states only; {machine}; {seconds:.0f} s).",
        "",
        f"## Physics started at the quasi-static pose ({n_mismatch} states where one method rests and the other does not)",
        "",
        "Rows: quasi-static status / default physics status (dropped 5 mm above the best-fit plane, the "
        "validation's reference). Columns: MuJoCo started at the quasi-static pose "
        "(`AssessOptions(overlay=\"quasistatic\")`); `rest_moved` is a rest more than 5 cm or 5 deg away.",
        "",
        *table(from_qs, "quasi-static / physics", cols),
        "",
        f"## Option (a), following the motion, against the physics ({n_slides} states that slide)",
        "",
        f"Rows: default physics status; columns: the prototype's end after walking down U* in {args.step * 100:g} cm "
        f"steps (at most {MAX_WALK} m; `slides`: still not held there; `stuck`: off the map or U* flat). "
        "Option (b) (`AssessOptions(slides=\"physics\")`, built) gives these states the physics answer from the "
        "quasi-static pose: the `handed_status` column of the validation's CSV.",
        "",
        *table(follows, "physics", cols + ["slides", "stuck"]),
        "",
        "Option (b) on the same states (the physics from the quasi-static pose, as stored by the validation):",
        "",
        *table(handed, "physics", cols),
        "",
    ]
    OUT.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
