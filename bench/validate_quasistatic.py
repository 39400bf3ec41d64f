"""Validate the quasi-static stabiliser against physics (MuJoCo) on a fixed suite of >= 500 states.

Suite: planes 0-80 deg in 5 deg steps (and 1 deg steps about the friction's limit), rough patches
0-20 cm at three correlation lengths, steps up and down, stairs, walls of 0.3, 0.6 and 1.2 m
against and beside the robot, cross-slopes of 20-40 deg, the NIST arena meshes of
../shared/data/nist (tiled 3 x 3, rasterised at 0.05 m), and the tall robot
tests/data/talos_mast.yaml on planes, cross-slopes and rough ground (issue 20).
For every state both methods run at the same prescribed (x, y, yaw); the script reports the
distributions of |droll|, |dpitch|, |dz| and of the cost differences, per terrain family and
overall, against the targets of issue 3 (median angle <= 0.5 deg, p95 angle <= 2 deg,
p95 |dz| <= 2 cm). It also re-runs the quasi-static solver at the pose physics drifted to, to tell
drift apart from disagreement about the rest pose, and prints the confusion matrix of the
quasi-static status against the physics status (a physics rest more than `MOVED_M` or `MOVED_DEG`
from the prescribed state is "rest_moved": the robot slid or rolled before it came to rest) with
issue 20's targets.

Writes docs/quasistatic-validation.md (tables), .json (summary) and .csv (one row per state).

    .venv/bin/python bench/validate_quasistatic.py            # full suite (several minutes)
    .venv/bin/python bench/validate_quasistatic.py --quick    # ~80 states, for a smoke run
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from tracktrav.options import AssessOptions
from tracktrav.pipeline import assess_many
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.terrain.dem import Terrain

ROOT = Path(__file__).resolve().parents[1]
MAST = ROOT / "tests" / "data" / "talos_mast.yaml"
#: a physics rest this far (m, deg) from the prescribed (x, y, yaw) is a robot that slid or rolled
MOVED_M, MOVED_DEG = 0.05, 5.0
#: issue 20's targets (unambiguous states)
TARGETS_20 = {"qs_rest_physics_rest": 0.99, "physics_rest_qs_rest": 0.95, "plane_limit_deg": 1.0,
              "both_rest_median_deg": 0.1, "both_rest_p95_deg": 2.0, "both_rest_p95_dz_m": 0.02}
NIST = ROOT.parent / "shared" / "data" / "nist"
#: issue 10's targets, over the unambiguous states
TARGETS = {"median_angle_deg": 0.2, "p95_angle_deg": 2.0, "p95_dz_m": 0.02}
#: the two changed starts of physics that measure how well defined a rest is (2 mm lower, 0.3 deg
#: more roll), and the spread between the three physics runs past which a state is ambiguous
PERTURBED = (AssessOptions(drop_height=0.003), AssessOptions(overlay_roll=float(np.radians(0.3))))
AMBIGUOUS_DEG = 2.0


def assess_batch(terrain, robot, states):
    return assess_many(terrain, robot, states, method="quasistatic")


def _states_in(terrain, robot, n, rng, margin=0.25):
    x0, x1, y0, y1 = terrain.bounds
    m = robot.reach + margin
    return np.column_stack([rng.uniform(x0 + m, x1 - m, n), rng.uniform(y0 + m, y1 - m, n),
                            rng.uniform(-np.pi, np.pi, n)])


def _wall(height, thickness=0.3, at=0.6, size=4.0):
    """Flat ground with a wall of ``height`` (m) across it, its near face at x = ``at``."""
    t = gen.plane(size, 0.05)
    ys, xs = np.mgrid[:t.shape[0], :t.shape[1]]
    x = t.origin[0] + xs * t.resolution
    return Terrain(np.where((x >= at) & (x <= at + thickness), height, 0.0), t.resolution, t.origin)


def _at_origin(yaws):
    return np.column_stack([np.zeros_like(yaws), np.zeros_like(yaws), yaws])


def suite_new(quick: bool, mast: bool):
    """Issue 20's additions: yield (family, label, terrain, states, robot key)."""
    k = 2 if quick else 1
    robot = "talos_mast" if mast else "talos"
    tag = " (mast)" if mast else ""
    for slope in range(30 if quick else 0, 85, 5):
        t = gen.plane(3.0, 0.05, slope=np.radians(slope), aspect=0.3)
        yaws = 0.3 + np.linspace(-np.pi, np.pi, (8 if mast else 12) // k, endpoint=False)
        yield "plane", f"plane {slope} deg{tag}", t, _at_origin(yaws), robot
    for slope in (31, 32, 33, 34, 36, 37, 38, 39):  # with 35, 40: 1 deg steps about atan(0.75) = 36.9 deg
        t = gen.plane(3.0, 0.05, slope=np.radians(slope), aspect=0.3)
        yield "plane", f"plane {slope} deg{tag}", t, _at_origin(0.3 + np.array([0.0, np.pi / 2, np.pi])), robot
    for slope in (20, 25, 30, 35, 40):
        t = gen.plane(3.0, 0.05, slope=np.radians(slope), aspect=0.3)
        yaws = 0.3 + np.array([np.pi / 2, -np.pi / 2, np.pi / 2 + 0.3, -np.pi / 2 - 0.3])
        yield "cross_slope", f"cross-slope {slope} deg{tag}", t, _at_origin(yaws), robot
    if mast:
        rng = np.random.default_rng(7)
        for rough in (0.05, 0.10):
            t = gen.rough(4.0, 0.05, roughness=rough, correlation_length=0.2, rng=rng)
            yield "rough", f"rough {rough:.2f} m corr 0.2 m{tag}", t, _states_in(t, RobotModel.load(MAST), 16 // k,
                                                                                     rng), robot
        return
    rng = np.random.default_rng(11)
    for height in (0.3, 0.6, 1.2):
        t = _wall(height)
        # against: facing it (or backing into it) with the front 0-0.3 m over its near face at x = 0.6
        xs = np.linspace(0.05, 0.35, 8 // k)
        yaws = rng.choice([0.0, np.pi, 0.3, -0.3], len(xs))
        yield "wall", f"wall {height} m against", t, np.column_stack([xs, rng.uniform(-0.3, 0.3, len(xs)), yaws]), robot
        # beside: along it, its side 0.1 m short of the face to 0.1 m over it
        xs = np.linspace(0.2, 0.4, 6 // k)
        yaws = rng.choice([np.pi / 2, -np.pi / 2], len(xs))
        yield "wall", f"wall {height} m beside", t, np.column_stack([xs, rng.uniform(-0.3, 0.3, len(xs)), yaws]), robot


def suite(robot, quick: bool):
    """Yield (family, label, terrain, states (n, 3))."""
    rng = np.random.default_rng(2026)
    k = 4 if quick else 1  # quick: a quarter of the states
    for rough in (0.0, 0.05, 0.10, 0.15, 0.20):
        for corr in (0.1, 0.2, 0.4):
            t = gen.rough(4.0, 0.05, roughness=rough, correlation_length=corr, rng=rng)
            yield "rough", f"rough {rough:.2f} m corr {corr} m", t, _states_in(t, robot, 18 // k, rng)
    for height in (0.05, 0.10, 0.15, 0.20, -0.15):
        t = gen.step(4.0, 0.05, height=height, position=0.0)
        xs = np.linspace(-0.7, 0.7, 12 // k)
        yaws = rng.choice([0.0, np.pi, 0.4, -0.4, np.pi / 2], len(xs))
        yield "step", f"step {height:+.2f} m", t, np.column_stack([xs, rng.uniform(-0.3, 0.3, len(xs)), yaws])
    for rise, run in ((0.17, 0.29), (0.12, 0.30)):
        t = gen.stairs(4.0, 0.05, rise=rise, run=run, count=6, start=-0.5)
        xs = np.linspace(-1.0, 1.4, 20 // k)
        yaws = rng.choice([0.0, np.pi, 0.2, -0.2], len(xs))
        yield "stairs", f"stairs {rise}/{run}", t, np.column_stack([xs, rng.uniform(-0.3, 0.3, len(xs)), yaws])
    from tracktrav.terrain.io import import_terrain

    for name in ("stepfield", "full_ramp", "half_ramp", "elevated_ramps", "stairs_120_solid", "stairs_120"):
        path = NIST / f"{name}.dae"
        if not path.exists():
            continue
        t = import_terrain(path, 0.05, tile=(3, 3)).terrain
        yield "nist", f"nist {name}", t, _states_in(t, robot, 20 // k, rng, margin=0.1)


def _typed(r: dict) -> dict:
    """A CSV row back to numbers and booleans."""
    out = {}
    for k, v in r.items():
        if v in ("True", "False"):
            out[k] = v == "True"
        else:
            try:
                out[k] = float(v)
            except ValueError:
                out[k] = v
    return out


def physics_class(b, i) -> str:
    """Row i's physics status, a rest far from the prescribed state being "rest_moved"."""
    moved = not (np.hypot(b.dx[i], b.dy[i]) <= MOVED_M and abs(np.degrees(b.dyaw[i])) <= MOVED_DEG)
    return "rest_moved" if b.status[i] == "rest" and moved else b.status[i]


QS_CLASSES = ("rest", "slides", "tipped_over", "not_converged", "left_terrain", "invalid")
PHYS_CLASSES = ("rest", "rest_moved", "tipped_over", "not_converged", "left_terrain", "invalid")


def confusion(rows) -> dict:
    """{qs status: {physics status: count}}."""
    out = {a: dict.fromkeys(PHYS_CLASSES, 0) for a in QS_CLASSES}
    for r in rows:
        out[r["qs_status"]][r["phys_status"]] += 1
    return out


def plane_limits(rows) -> list[dict]:
    """Per robot and yaw on the planes: the largest slope each method calls a rest (the slopes
    below it all rests too), and their difference."""
    out = []
    planes = [r for r in rows if r["family"] == "plane"]
    for robot in dict.fromkeys(r["robot"] for r in planes):
        sel = [r for r in planes if r["robot"] == robot]
        def wrap(deg):
            return round((deg + 180.0) % 360.0 - 180.0, 3)
        for yaw in sorted({wrap(r["yaw_deg"]) for r in sel}):
            by = sorted(((float(r["terrain"].split()[1]), r) for r in sel if wrap(r["yaw_deg"]) == yaw),
                        key=lambda sr: sr[0])
            if len(by) < 5:
                continue

            def largest(key):
                best = float("nan")
                for slope, r in by:
                    if r[key] != "rest":
                        break
                    best = slope
                return best
            q, ph = largest("qs_status"), largest("phys_status")
            fine = {31.0, 32.0, 33.0, 34.0, 35.0, 36.0, 37.0, 38.0, 39.0, 40.0} <= {sl for sl, _ in by}
            out.append({"robot": robot, "yaw_deg": yaw, "qs_deg": q, "physics_deg": ph, "diff_deg": abs(q - ph),
                        "fine": fine})
    return out


def handover_summary(rows, t_hand) -> dict:
    """Option (b): how the handed-over answers compare with the physics run from the overlay."""
    sl = [r for r in rows if r["qs_status"] == "slides"]
    return {"n": len(sl), "seconds_per_state": t_hand[0] / t_hand[1] if t_hand[1] else float("nan"),
            "handed": {c: sum(r["handed_status"] == c for r in sl) for c in PHYS_CLASSES},
            "physics": {c: sum(r["phys_status"] == c for r in sl) for c in PHYS_CLASSES},
            "same_status_as_physics": float(np.mean([r["handed_status"] == r["phys_status"] for r in sl])) if sl
            else float("nan")}


def targets_20(rows) -> dict:
    """Issue 20's measures over the unambiguous states."""
    clear = [r for r in rows if not r["ambiguous"]]
    qs_rest = [r for r in clear if r["qs_status"] == "rest"]
    ph_rest = [r for r in clear if r["phys_status"] == "rest"]
    both = [r for r in clear if r["qs_status"] == "rest" and r["phys_status"] == "rest" and r.get("valid")]
    ang = [r["abs_droll_deg"] for r in both] + [r["abs_dpitch_deg"] for r in both]
    limits = plane_limits(rows)
    # option (b): a state that slides gets the physics answer from the quasi-static pose
    handed = [r["handed_status"] if r["qs_status"] == "slides" and r["handed_status"] else r["qs_status"] for r in clear]
    b_rest = [r for r, h in zip(clear, handed) if h == "rest"]
    return {
        "handed_qs_rest_physics_rest": float(np.mean([r["phys_status"] == "rest" for r in b_rest])) if b_rest
        else float("nan"),
        "handed_physics_rest_qs_rest": float(np.mean([h == "rest" for r, h in zip(clear, handed)
                                                      if r["phys_status"] == "rest"])) if ph_rest else float("nan"),
        "n_handed_rest": len(b_rest),
        "n_unambiguous": len(clear), "n_all": len(rows),
        "qs_rest_physics_rest": float(np.mean([r["phys_status"] == "rest" for r in qs_rest])) if qs_rest else float("nan"),
        "physics_rest_qs_rest": float(np.mean([r["qs_status"] == "rest" for r in ph_rest])) if ph_rest else float("nan"),
        "n_qs_rest": len(qs_rest), "n_physics_rest": len(ph_rest), "n_both_rest": len(both),
        # over the yaws swept in 1 deg steps (the others, in 5 deg steps, cannot resolve 1 deg)
        "plane_limit_deg": max((x["diff_deg"] for x in limits if x["fine"]), default=float("nan")),
        "both_rest_median_deg": _pct(ang, 50), "both_rest_p95_deg": _pct(ang, 95),
        "both_rest_p95_dz_m": _pct([r["abs_dz_m"] for r in both], 95),
        "plane_limits": limits,
    }


def _pct(values, q):
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.percentile(v, q)) if len(v) else float("nan")


def summarise(rows, keys):
    out = {}
    for key in keys:
        v = [r[key] for r in rows]
        out[key] = {"median": _pct(v, 50), "p95": _pct(v, 95), "max": _pct(v, 100)}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--out", default=str(ROOT / "docs" / "quasistatic-validation"))
    ap.add_argument("--only-new", action="store_true", help="only issue 20's additions (planes to 80 deg, walls, "
                                                             "cross-slopes, the tall robot)")
    ap.add_argument("--markdown-only", action="store_true", help="rewrite the .md from the .json and .csv")
    args = ap.parse_args()
    if args.markdown_only:
        out = Path(args.out)
        with open(out.with_suffix(".csv"), newline="") as fh:
            rows = [_typed(r) for r in csv.DictReader(fh, restval="")]
        for r in rows:  # _typed turns empty fields to "" and keeps the statuses as strings
            r["handed_status"] = r.get("handed_status") or ""
        summary = json.loads(out.with_suffix(".json").read_text())
        summary["issue20"] = targets_20(rows)  # measures added since the physics ran are computed from its rows
        out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
        write_markdown(out.with_suffix(".md"), summary, [r for r in rows if r["valid"]])
        return
    robots = {"talos": RobotModel.load(args.robot), "talos_mast": RobotModel.load(MAST)}
    rows = []
    t_phys = t_qs = 0.0
    n_phys = 0
    t_hand = [0.0, 0]  # seconds and states of the hand-overs
    old = () if args.only_new else ((f, lab, t, st, "talos") for f, lab, t, st in suite(robots["talos"], args.quick))
    for family, label, terrain, states, key in itertools.chain(old, suite_new(args.quick, False),
                                                                suite_new(args.quick, True)):
        robot = robots[key]
        t0 = time.perf_counter()
        p = assess_many(terrain, robot, states, method="physics", workers=1)
        t_phys += time.perf_counter() - t0
        n_phys += len(states)
        perturbed = [assess_many(terrain, robot, states, method="physics", workers=2, options=o) for o in PERTURBED]
        t0 = time.perf_counter()
        q = assess_batch(terrain, robot, states)
        t_qs += time.perf_counter() - t0
        # option (b) of issue 20: the states that slide handed to the physics from the quasi-static pose
        sl = np.array([st == "slides" for st in q.status], dtype=bool)
        handed = {}
        if sl.any():
            t0 = time.perf_counter()
            h = assess_many(terrain, robot, states[sl], method="quasistatic", options=AssessOptions(slides="physics"))
            t_hand[0] += time.perf_counter() - t0
            t_hand[1] += int(sl.sum())
            handed = {int(i): physics_class(h, k) for k, i in enumerate(np.nonzero(sl)[0])}
        # the quasi-static answer at the pose physics drifted to (separates drift from disagreement)
        drifted = np.column_stack([p.x, p.y, p.yaw])
        ok = p.valid & np.isfinite(drifted).all(axis=1)
        qd = assess_batch(terrain, robot, np.where(ok[:, None], drifted, states))
        for i in range(len(states)):
            classes = [physics_class(b, i) for b in (p, *perturbed)]
            phys_class = classes[0]
            runs = [(p.roll[i], p.pitch[i])] + [(b.roll[i], b.pitch[i]) for b in perturbed]
            spread = max(np.degrees(max(abs(a[0] - c[0]), abs(a[1] - c[1]))) for a in runs for c in runs)
            head = {"family": family, "terrain": label, "robot": key, "x": states[i, 0], "y": states[i, 1],
                    "yaw_deg": float(np.degrees(states[i, 2])), "qs_status": q.status[i], "phys_status": phys_class,
                    "qs_reason": q.reason[i], "phys_reason": p.reason[i], "handed_status": handed.get(i, ""),
                    "physics_spread_deg": float(spread) if np.isfinite(spread) else float("inf"),
                    # ambiguous: the three physics runs disagree on the status, or rest over 2 deg apart
                    "ambiguous": len(set(classes)) > 1 or (phys_class == "rest" and not spread <= AMBIGUOUS_DEG)}
            if not (p.valid[i] and q.valid[i]):
                rows.append({**head, "valid": False, "reason": p.reason[i] or q.reason[i]})
                continue
            r = {**head, "valid": True, "reason": "",
                 "phys_converged": bool(p.converged[i]), "qs_converged": bool(q.converged[i]),
                 "qs_iterations": int(q.steps[i]),
                 "drift_xy_m": float(np.hypot(p.dx[i], p.dy[i])), "drift_yaw_deg": float(np.degrees(p.dyaw[i]))}
            for name in ("z", "roll", "pitch", "G", "O", "A"):
                scale = 1.0 if name in ("z", "G", "O", "A") else 180 / np.pi
                unit = "_m" if name in ("z", "G") else ("_deg" if scale != 1.0 else "")
                r[f"phys_{name}{unit}"] = float(getattr(p, name)[i] * scale)
                r[f"qs_{name}{unit}"] = float(getattr(q, name)[i] * scale)
                r[f"abs_d{name}{unit}"] = abs(r[f"phys_{name}{unit}"] - r[f"qs_{name}{unit}"])
                if name in ("z", "roll", "pitch"):
                    r[f"abs_d{name}{unit}_at_drifted"] = float(abs(getattr(p, name)[i] - getattr(qd, name)[i]) * scale)
            r["abs_dangle_deg"] = max(r["abs_droll_deg"], r["abs_dpitch_deg"])
            r["abs_dbogie_deg"] = float(np.degrees(np.abs(p.bogie_angles[i] - q.bogie_angles[i]).max()))
            r["abs_dflipper_deg"] = float(np.degrees(np.abs(p.flipper_angles[i] - q.flipper_angles[i]).max()))
            rows.append(r)
        done = [r for r in rows if r.get("valid") and r["terrain"] == label]
        if done:
            print(f"{label:32s} n={len(done):3d}  med|dang|={np.median([r['abs_dangle_deg'] for r in done]):5.2f} deg  "
                  f"max|dang|={max(r['abs_dangle_deg'] for r in done):6.2f} deg  "
                  f"med|dz|={1e3 * np.median([r['abs_dz_m'] for r in done]):5.1f} mm", flush=True)

    t20 = targets_20(rows)
    conf_all, conf_clear = confusion(rows), confusion([r for r in rows if not r["ambiguous"]])
    kinds = dict.fromkeys(r["family"] for r in rows)
    ambiguous_all = {f: float(np.mean([r["ambiguous"] for r in rows if r["family"] == f])) for f in kinds}
    valid = [r for r in rows if r["valid"]]
    keys = ["abs_droll_deg", "abs_dpitch_deg", "abs_dangle_deg", "abs_dz_m", "abs_dG_m", "abs_dO", "abs_dA",
            "abs_dbogie_deg", "abs_dflipper_deg", "abs_droll_deg_at_drifted", "abs_dpitch_deg_at_drifted",
            "abs_dz_m_at_drifted", "drift_xy_m", "drift_yaw_deg"]
    overall = summarise(valid, keys)
    families = {f: summarise([r for r in valid if r["family"] == f], keys)
                for f in dict.fromkeys(r["family"] for r in valid)}
    counts = {f: sum(r["family"] == f for r in valid) for f in families}
    clear = [r for r in valid if not r["ambiguous"]]
    angles = [r["abs_droll_deg"] for r in clear] + [r["abs_dpitch_deg"] for r in clear]
    met = {"median_angle_deg": _pct(angles, 50), "p95_angle_deg": _pct(angles, 95),
           "p95_dz_m": _pct([r["abs_dz_m"] for r in clear], 95)}
    ambiguous_share = {f: float(np.mean([r["ambiguous"] for r in valid if r["family"] == f])) for f in families}
    planes = [r for r in valid if r["family"] == "plane"]
    plane_check = {"max_angle_deg": max(r["abs_dangle_deg"] for r in planes) if planes else float("nan"),
                   "max_dz_m": max(r["abs_dz_m"] for r in planes) if planes else float("nan")}

    def measured(subset):
        ang = [r["abs_droll_deg"] for r in subset] + [r["abs_dpitch_deg"] for r in subset]
        return {"n": len(subset), "median_angle_deg": _pct(ang, 50), "p95_angle_deg": _pct(ang, 95),
                "p95_dz_m": _pct([r["abs_dz_m"] for r in subset], 95)}

    subsets = {
        "all": measured(valid),
        "unambiguous (the targets)": measured(clear),
        "ambiguous": measured([r for r in valid if r["ambiguous"]]),
        "physics converged": measured([r for r in valid if r["phys_converged"]]),
        "physics converged, drift < 2 cm": measured([r for r in valid if r["phys_converged"] and r["drift_xy_m"] < 0.02]),
        "synthetic only (no NIST tiles)": measured([r for r in valid if r["family"] != "nist"]),
        "roughness <= 0.10 m and no NIST": measured([r for r in valid if r["family"] != "nist" and not (
            r["family"] == "rough" and float(r["terrain"].split()[1]) > 0.10)]),
    }
    summary = {
        "robot": args.robot, "states": len(rows), "valid": len(valid), "counts": counts,
        "machine": {"processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count()},
        "targets": TARGETS, "measured": met, "ambiguous_share": ambiguous_share, "planes": plane_check,
        "ambiguous_threshold_deg": AMBIGUOUS_DEG,
        "targets_met": {k: bool(met[k] <= TARGETS[k]) for k in TARGETS},
        "overall": overall, "families": families, "subsets": subsets,
        "handover": handover_summary(rows, t_hand), "issue20": t20, "confusion_all": conf_all, "confusion_unambiguous": conf_clear,
        "ambiguous_share_all_states": ambiguous_all, "moved_threshold": {"m": MOVED_M, "deg": MOVED_DEG},
        "friction": {k: r.friction for k, r in robots.items()},
        "physics_states_per_s": n_phys / t_phys, "quasistatic_states_per_s_incl_compile": n_phys / t_qs,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
    fields = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("family", "terrain", "x", "y", "yaw_deg"), k))
    with open(out.with_suffix(".csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    write_markdown(out.with_suffix(".md"), summary, valid)
    print(json.dumps({"measured": met, "targets_met": summary["targets_met"], "valid": len(valid),
                      "states": len(rows)}, indent=1))
    for name, conf in (("all states", conf_all), ("unambiguous states", conf_clear)):
        print(f"\nconfusion, {name} (rows quasi-static, columns physics):\n" + confusion_table(conf))
    print("\n" + "\n".join(targets_table(t20)))
    print("\nhand-over (option b):", json.dumps(summary["handover"]))


WHY = """## Why they disagree where they do

- **Planes** agree to 0.05 deg and 0.3 mm up to 30 deg (MuJoCo's soft contacts sink about
  0.1-0.3 mm; the quasi-static pose touches exactly).
- **Steep planes: the physics holds more than its friction.** With friction 0.75 Coulomb's law
  holds a robot up to atan(0.75) = 36.9 deg, and the quasi-static solver slides from 37 deg; the
  physics rests to 40-41 deg (and with the "noslip" contacts to 42 deg). Cause: MuJoCo's
  height-field collision gives about 30 % of the belt and wheel contacts on a plane a normal
  perpendicular to the plane (38 of 132 contacts on a 38 deg plane, 46 of 156 on level ground: the
  side faces of the height field's prisms), and such a contact pushes along the slope with no
  friction limit. Until the physics scene drops those contacts, the largest slope called a rest
  differs by about 4 deg, and states on 37-41 deg planes are `slides` against a physics `rest`.
- **Pinned base.** The quasi-static base stays at (x, y, yaw); the equilibrium test (issue 20)
  says when the contacts cannot hold it there (`slides`, or `tipped_over` when no friction would
  do); it does not follow the motion, so a physics rest reached after sliding (`rest_moved`) is
  not a rest at the prescribed state for either method.
- **Where they disagree, the quasi-static rest is the physics scene's own equilibrium**
  (`docs/quasistatic-disagreements.md`, `python bench/validate_disagreements.py`): started at the
  quasi-static pose instead of dropped, MuJoCo rests there (within 5 cm and 5 deg) in most of the
  states where the quasi-static solver says rest and the dropped physics does not, and in most
  of those it says slide; the dropped robot reaches another rest with the momentum of its fall.
  Following the motion (option (a), measured there as a prototype) does worse than handing over
  (option (b)).
- **Both see the same ground**: MuJoCo's height-field triangles (`tracktrav.terrain.surface`), so
  the surfaces no longer differ on rough ground (the previous solver read a bilinear DEM).
- **Balanced on an edge (steps, stairs, tile borders).** With its centre of mass over a step edge
  or a nosing, physics tips over the edge and rolls the base off the prescribed (x, y) (the
  `drift` columns); the quasi-static solver keeps the base at (x, y, yaw) by construction, so the
  robot would have to slide over the edge to tip, and it rests on the nearest constrained minimum
  instead. Re-running it at the pose physics drifted to (the "Drift" table) removes part of it.
- **NIST tiles.** The meshes are tiled 3 x 3; physics slides or rolls off their steps and cliffs
  (roll past 90 deg on the stairs tiles, often not at rest); a rest with the base pinned cannot
  fall. 28 % of their states are ambiguous (physics started three ways disagrees with itself).
- **Very rough ground (0.15-0.20 m at 0.1-0.2 m correlation).** The rest is not unique: several
  local minima of the potential energy lie a few degrees apart; physics reaches one by falling
  with momentum, the solver the one its descent from the best-fit plane reaches (on the largest
  stairs disagreement the physics pose is feasible for the solver and 2.3 J lower).
- **Flippers** follow the pose discontinuously: a flipper that just misses a bump goes on to its
  limit (80 deg) where the other method's touches at 20 deg, hence the large flipper p95; A
  follows the support polygon, so its tail follows the flippers'.
"""


def confusion_table(conf) -> str:
    used = [c for c in PHYS_CLASSES if any(conf[a][c] for a in QS_CLASSES)]
    lines = ["| quasi-static \\ physics | " + " | ".join(used) + " | total |", "|---" * (len(used) + 2) + "|"]
    for a in QS_CLASSES:
        n = sum(conf[a].values())
        if n:
            lines.append(f"| {a} | " + " | ".join(str(conf[a][c]) for c in used) + f" | {n} |")
    return "\n".join(lines)


def targets_table(t) -> list[str]:
    def ok(key, value, good):
        return "met" if good(value) else "NOT met"
    T = TARGETS_20
    return [
        "| measure (unambiguous states) | target | measured | |", "|---|---|---|---|",
        f"| called rest by quasi-static that physics also rests | >= 99 % | {100 * t['qs_rest_physics_rest']:.1f} % "
        f"(of {t['n_qs_rest']}) | {ok('a', t['qs_rest_physics_rest'], lambda v: v >= T['qs_rest_physics_rest'])} |",
        f"| called rest by physics that quasi-static also rests | >= 95 % | {100 * t['physics_rest_qs_rest']:.1f} % "
        f"(of {t['n_physics_rest']}) | {ok('b', t['physics_rest_qs_rest'], lambda v: v >= T['physics_rest_qs_rest'])} |",
        f"| the same with option (b) (`slides=\"physics\"`) | >= 99 % | {100 * t['handed_qs_rest_physics_rest']:.1f} % "
        f"(of {t['n_handed_rest']}) | {ok('a', t['handed_qs_rest_physics_rest'], lambda v: v >= T['qs_rest_physics_rest'])} |",
        f"| the same with option (b) | >= 95 % | {100 * t['handed_physics_rest_qs_rest']:.1f} % "
        f"(of {t['n_physics_rest']}) | {ok('b', t['handed_physics_rest_qs_rest'], lambda v: v >= T['physics_rest_qs_rest'])} |",
        f"| planes: largest slope called rest, worst difference | <= 1 deg | {t['plane_limit_deg']:.1f} deg | "
        f"{ok('c', t['plane_limit_deg'], lambda v: v <= T['plane_limit_deg'])} |",
        f"| both rest: roll/pitch median | <= 0.1 deg | {t['both_rest_median_deg']:.3f} deg (n = {t['n_both_rest']}) | "
        f"{ok('d', t['both_rest_median_deg'], lambda v: v <= T['both_rest_median_deg'])} |",
        f"| both rest: roll/pitch p95 | <= 2 deg | {t['both_rest_p95_deg']:.2f} deg | "
        f"{ok('e', t['both_rest_p95_deg'], lambda v: v <= T['both_rest_p95_deg'])} |",
        f"| both rest: p95 abs(dz) | <= 2 cm | {100 * t['both_rest_p95_dz_m']:.2f} cm | "
        f"{ok('f', t['both_rest_p95_dz_m'], lambda v: v <= T['both_rest_p95_dz_m'])} |",
        "| drift | within 2 cm of physics | not modelled (states that slide are `slides`, or handed to the physics "
        "with `AssessOptions(slides=\"physics\")`) | - |",
    ]


def write_markdown(path, s, valid):
    def row(name, stats, keys):
        return f"| {name} | " + " | ".join(
            f"{stats[k]['median']:.3g} / {stats[k]['p95']:.3g} / {stats[k]['max']:.3g}" for k in keys) + " |"

    keys = ["abs_droll_deg", "abs_dpitch_deg", "abs_dz_m", "abs_dG_m", "abs_dO", "abs_dA", "abs_dflipper_deg"]
    lines = [
        "# Quasi-static vs physics: validation",
        "",
        f"Generated by `bench/validate_quasistatic.py` (robot `{s['robot']}`, {s['valid']} valid states of "
        f"{s['states']}; machine: {s['machine']['processor']}, {s['machine']['cpu_count']} CPUs). "
        "Both methods at the same prescribed (x, y, yaw); physics = MuJoCo Algorithm 1 + 2 with default "
        "`AssessOptions`. Per-state rows: `quasistatic-validation.csv`; summary: `quasistatic-validation.json`.",
        "",
        "## Status and pose against the physics (issue 20)",
        "",
        f"Friction: the robots' own ({', '.join(f'{k} {v:g}' for k, v in s['friction'].items())}), in both methods. "
        f"A physics rest more than {100 * MOVED_M:.0f} cm or {MOVED_DEG:.0f} deg from the prescribed state is "
        "`rest_moved` (the robot slid or rolled first): not a rest at the prescribed state. A state is ambiguous "
        "when the three physics runs (below) disagree on the status, or rest more than "
        f"{AMBIGUOUS_DEG:.0f} deg apart.",
        "",
        *targets_table(s["issue20"]),
        "",
        "Ambiguous share per terrain kind (all states): "
        + ", ".join(f"{f} {100 * v:.0f} %" for f, v in s["ambiguous_share_all_states"].items()) + ".",
        "",
        f"### Confusion, all {s['issue20']['n_all']} states (rows quasi-static, columns physics)",
        "",
        confusion_table(s["confusion_all"]),
        "",
        f"### Confusion, the {s['issue20']['n_unambiguous']} unambiguous states",
        "",
        confusion_table(s["confusion_unambiguous"]),
        "",
        "### States that slide, handed to the physics (`AssessOptions(slides=\"physics\")`, option (b))",
        "",
        f"{s['handover']['n']} states slide; handed over at {1e3 * s['handover']['seconds_per_state']:.0f} ms a state "
        "(wall time of `assess_many` on each terrain's few sliding states: mostly the start of its physics process "
        "pool and the scene's compilation, which a large batch shares). Their physics answers from that pose: "
        + ", ".join(f"{k} {v}" for k, v in s["handover"]["handed"].items() if v)
        + "; from the default overlay: " + ", ".join(f"{k} {v}" for k, v in s["handover"]["physics"].items() if v)
        + f" (same status on {100 * s['handover']['same_status_as_physics']:.0f} %).",
        "",
        "### Planes: the largest slope each method calls a rest (per robot and yaw; 1 deg steps from 31 to 40 deg "
        "at three yaws, 5 deg elsewhere)",
        "",
        "| robot | yaw deg | steps | quasi-static deg | physics deg |",
        "|---|---|---|---|---|",
        *[f"| {x['robot']} | {x['yaw_deg']:.0f} | {'1 deg' if x['fine'] else '5 deg'} | {x['qs_deg']:.0f} | "
          f"{x['physics_deg']:.0f} |"
          for x in s["issue20"]["plane_limits"]],
        "",
        "## Targets (issue 10), over the unambiguous states",
        "",
        f"A state is ambiguous when physics started three ways (as given, {1000 * (0.005 - PERTURBED[0].drop_height):.0f} mm "
        f"lower, {np.degrees(PERTURBED[1].overlay_roll):.1f} deg more roll) rests at poses more than "
        f"{AMBIGUOUS_DEG:.0f} deg apart: its rest is not well defined, and no single answer can match it.",
        "",
        "| measure | target | measured | met |",
        "|---|---|---|---|",
        f"| median angle difference (roll and pitch) | <= 0.2 deg | {s['measured']['median_angle_deg']:.3f} deg | "
        f"{s['targets_met']['median_angle_deg']} |",
        f"| 95th percentile angle difference | <= 2 deg | {s['measured']['p95_angle_deg']:.3f} deg | "
        f"{s['targets_met']['p95_angle_deg']} |",
        f"| 95th percentile abs(dz) | <= 2 cm | {100 * s['measured']['p95_dz_m']:.2f} cm | {s['targets_met']['p95_dz_m']} |",
        f"| planes: largest angle / abs(dz) | <= 0.05 deg / 0.5 mm | {s['planes']['max_angle_deg']:.3f} deg / "
        f"{1000 * s['planes']['max_dz_m']:.2f} mm | {s['planes']['max_angle_deg'] <= 0.05 and s['planes']['max_dz_m'] <= 5e-4} |",
        "",
        "Ambiguous share per terrain kind: " + ", ".join(f"{f} {100 * v:.0f} %" for f, v in s["ambiguous_share"].items()) + ".",
        "",
        "## Distributions (median / p95 / max of the absolute difference)",
        "",
        "| family (n) | roll deg | pitch deg | z m | G m | O | A | flipper deg |",
        "|---|---|---|---|---|---|---|---|",
        row(f"all ({s['valid']})", s["overall"], keys),
    ]
    lines += [row(f"{f} ({s['counts'][f]})", st, keys) for f, st in s["families"].items()]
    lines += ["", "## Targets on subsets", "", "| subset | n | median angle deg | p95 angle deg | p95 abs(dz) cm |",
              "|---|---|---|---|---|"]
    lines += [f"| {name} | {m['n']} | {m['median_angle_deg']:.3f} | {m['p95_angle_deg']:.2f} | {100 * m['p95_dz_m']:.2f} |"
              for name, m in s["subsets"].items()]
    dk = ["abs_droll_deg_at_drifted", "abs_dpitch_deg_at_drifted", "abs_dz_m_at_drifted", "drift_xy_m", "drift_yaw_deg"]
    lines += ["", "## Drift: quasi-static re-run at the pose physics drifted to", "",
              "| family | roll deg | pitch deg | z m | physics drift xy m | drift yaw deg |", "|---|---|---|---|---|---|",
              row("all", s["overall"], dk)]
    lines += [row(f, st, dk) for f, st in s["families"].items()]
    worst = sorted(valid, key=lambda r: -r["abs_dangle_deg"])[:12]
    lines += ["", "## Largest disagreements", "",
              "| terrain | x | y | yaw deg | phys roll/pitch deg | qs roll/pitch deg | phys z | qs z | drift xy m |",
              "|---|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['terrain']} | {r['x']:.2f} | {r['y']:.2f} | {r['yaw_deg']:.0f} | "
              f"{r['phys_roll_deg']:.1f} / {r['phys_pitch_deg']:.1f} | {r['qs_roll_deg']:.1f} / {r['qs_pitch_deg']:.1f} | "
              f"{r['phys_z_m']:.3f} | {r['qs_z_m']:.3f} | {r['drift_xy_m']:.3f} |" for r in worst]
    lines += ["", WHY, ""]
    Path(path).write_text("\n".join(lines))


if __name__ == "__main__":
    main()
