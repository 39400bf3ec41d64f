"""Which MuJoCo contact settings make friction hold: convergence and yaw creep per terrain kind.

Runs the physics stabiliser on the validation suite of `validate_quasistatic.py` (planes, rough
patches, steps, stairs, NIST tiles) once per candidate `ContactSettings` (physics/scene.py) and
reports, per terrain family: the share of states that converge within the step cap, the steps
taken, the yaw creep |dyaw|, the drift in x, y, and the angle difference to the quasi-static
solver (the independent oracle of the validation; it does not depend on the candidate, so a
candidate that changes it is changing the answer, not only the convergence).

Writes ``--out``.md (tables) and .json (summary, one entry per candidate).

    .venv/bin/python bench/friction_hold.py --subsample 60                 # explore: 60 states
    .venv/bin/python bench/friction_hold.py --candidates baseline "mode noslip"   # the full suite
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from validate_quasistatic import assess_batch, suite  # noqa: E402

from tracktrav.physics import scene as physics_scene  # noqa: E402
from tracktrav.pipeline import assess, assess_many  # noqa: E402
from tracktrav.robot.model import RobotModel  # noqa: E402
from tracktrav.terrain import generators  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

HARD = (0.99, 0.999, 0.001)
# name -> changes to the baseline ContactSettings() (elliptic cones, impratio 1)
CANDIDATES = {
    "baseline": {},
    "impratio 2": {"impratio": 2.0},
    "impratio 3": {"impratio": 3.0},
    "impratio 5": {"impratio": 5.0},
    "impratio 10": {"impratio": 10.0},
    "impratio 30": {"impratio": 30.0},
    "impratio 100": {"impratio": 100.0},
    "noslip 5": {"noslip_iterations": 5},
    "noslip 10": {"noslip_iterations": 10},
    "noslip 20": {"noslip_iterations": 20},
    "impratio 10 + noslip 10": {"impratio": 10.0, "noslip_iterations": 10},
    "condim 4 (torsional 0.05)": {"condim": 4, "torsional": 0.05},
    "pyramidal + noslip 10": {"cone": "pyramidal", "noslip_iterations": 10},
    "solimp 0.99 0.999": {"solimp": (0.99, 0.999, 0.001)},
    "pyramidal": {"cone": "pyramidal"},
    "pyramidal + impratio 3": {"cone": "pyramidal", "impratio": 3.0},
    "impratio 3 + condim 4": {"impratio": 3.0, "condim": 4, "torsional": 0.05},
    "impratio 3 + noslip 10": {"impratio": 3.0, "noslip_iterations": 10},
    "pyramidal + noslip 20": {"cone": "pyramidal", "noslip_iterations": 20},
    "impratio 3 + margin 5 mm": {"impratio": 3.0, "margin": 0.005},
    "pyramidal + noslip 10 + margin 5 mm": {"cone": "pyramidal", "noslip_iterations": 10, "margin": 0.005},
    "pyramidal + noslip 30": {"cone": "pyramidal", "noslip_iterations": 30},
    "pyramidal + noslip 50": {"cone": "pyramidal", "noslip_iterations": 50},
    "pyramidal + noslip 10 + impratio 3": {"cone": "pyramidal", "noslip_iterations": 10, "impratio": 3.0},
    "pyramidal + noslip 20 + condim 4": {"cone": "pyramidal", "noslip_iterations": 20, "condim": 4,
                                         "torsional": 0.05},
    "hard (solimp 0.99 0.999 robot and terrain)": {"solimp": HARD, "terrain_solimp": HARD},
    "impratio 3 + hard": {"impratio": 3.0, "solimp": HARD, "terrain_solimp": HARD},
    "impratio 10 + hard": {"impratio": 10.0, "solimp": HARD, "terrain_solimp": HARD},
    "pyramidal + noslip 10 + hard": {"cone": "pyramidal", "noslip_iterations": 10, "solimp": HARD,
                                     "terrain_solimp": HARD},
}


def candidate_settings(name: str) -> dict:
    """Changes to `BASELINE_CONTACT` for a candidate name, or for a contact mode of the scene
    ("mode noslip", "mode elliptic")."""
    if name.startswith("mode "):
        base, mode = physics_scene.BASELINE_CONTACT, physics_scene.CONTACT_MODES[name[5:]]
        return {f: getattr(mode, f) for f in base.__dataclass_fields__ if getattr(mode, f) != getattr(base, f)}
    return CANDIDATES[name]


def _subsample(cases, n, seed=7):
    """Keep about n states, spread over every terrain in proportion (at least one each)."""
    total = sum(len(s) for *_, s in cases)
    if n is None or n >= total:
        return cases
    rng = np.random.default_rng(seed)
    out = []
    for family, label, terrain, states in cases:
        k = max(1, round(n * len(states) / total))
        out.append((family, label, terrain, states[np.sort(rng.choice(len(states), min(k, len(states)), replace=False))]))
    return out


@contextmanager
def contact_settings(**changes):
    """Compile the scenes inside the block with `BASELINE_CONTACT` plus ``changes``, whatever the
    contact mode: `physics.scene.get_scene` asks `contact_for` for its settings, so this stands in
    for it (the scene cache keys on the settings, so scenes of different settings never mix)."""
    settings = replace(physics_scene.BASELINE_CONTACT, **changes)
    real = physics_scene.contact_for
    physics_scene.contact_for = lambda mode, friction: settings
    try:
        yield settings
    finally:
        physics_scene.contact_for = real


def measure(cases, robot, changes, oracle):
    """Rows (one per valid state) of the physics result with ``changes`` to the contact settings."""
    rows = []
    with contact_settings(**changes):
        for family, label, terrain, states in cases:
            p = assess_many(terrain, robot, states, method="physics", workers=1)
            nan = np.full(len(states), np.nan)  # a batch of invalid states only has no timings
            ms = np.asarray(p.timings.get("stabilize", nan), dtype=float) + np.asarray(
                p.timings.get("articulate", nan), dtype=float)
            q = oracle[label]
            for i in range(len(states)):
                if not (p.valid[i] and q.valid[i]):
                    continue
                rows.append({
                    "family": family, "terrain": label, "converged": bool(p.converged[i]), "steps": int(p.steps[i]),
                    "abs_dyaw_deg": abs(float(np.degrees(p.dyaw[i]))),
                    "drift_xy_m": float(np.hypot(p.dx[i], p.dy[i])),
                    "dangle_qs_deg": float(np.degrees(max(abs(p.roll[i] - q.roll[i]), abs(p.pitch[i] - q.pitch[i])))),
                    "ms": float(ms[i])})
    return rows


def step_cost(robot, changes, n_states, repeats=3):
    """Algorithm 1 on the setting of bench_assess.py (10 m x 10 m, 0.05 m DEM, 5 cm roughness):
    median ms, median steps and median ms per step over ``n_states`` random states; the times
    are the median of ``repeats`` runs (the machine is shared)."""
    terrain = generators.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=0)
    rng = np.random.default_rng(1)
    states = np.column_stack([rng.uniform(-4, 4, (n_states, 2)), rng.uniform(-np.pi, np.pi, n_states)])
    runs = []
    with contact_settings(**changes):
        for _ in range(repeats):
            p = assess_many(terrain, robot, states, method="physics", workers=1)
            ms, steps = np.asarray(p.timings["stabilize"], dtype=float)[p.valid], p.steps[p.valid]
            runs.append((float(np.median(ms)), float(np.median(ms / steps))))
    return {"n": int(p.valid.sum()), "alg1_ms_median": float(np.median([r[0] for r in runs])),
            "steps_median": float(np.median(steps)), "ms_per_step_median": float(np.median([r[1] for r in runs])),
            "converged_pct": float(100 * p.converged[p.valid].mean()), "repeats": repeats}


def issue_case(robot, changes):
    """The creep stairs (stairs, size 4, resolution 0.05, count 5, start 0.3; state x 0.35,
    y 0, yaw 20 deg) at the default step cap and at 10 x it: (converged, steps, dyaw deg) each."""
    terrain = generators.stairs(4.0, 0.05, count=5, start=0.3)
    out = {}
    with contact_settings(**changes):
        for cap in (600, 6000):
            a = assess(terrain, robot, 0.35, 0.0, np.radians(20.0), method="physics", options={"max_steps": cap})
            out[cap] = (bool(a.converged), int(a.steps), float(np.degrees(a.dyaw)), float(np.degrees(a.pitch)))
    return out


def issue_table(cases) -> list[str]:
    lines = ["The creep stairs (x 0.35, y 0, yaw 20 deg):", "",
             "| settings | cap 600: at rest, steps, dyaw deg | cap 6000: at rest, steps, dyaw deg, pitch deg |",
             "|---|---|---|"]
    for name, c in cases.items():
        a, b = c[600], c[6000]
        lines.append(f"| {name} | {'yes' if a[0] else 'no'}, {a[1]}, {a[2]:.2f} | "
                     f"{'yes' if b[0] else 'no'}, {b[1]}, {b[2]:.2f}, {b[3]:.1f} |")
    return lines


def cost_table(costs, n_states) -> list[str]:
    lines = [f"Cost on the setting of bench_assess.py ({n_states} random states of a 10 m x 10 m, 0.05 m DEM with "
             "5 cm roughness, one core; times: median of 3 runs):", "",
             "| settings | Algorithm 1 ms (median) | steps (median) | ms per step (median) | converged % |",
             "|---|---|---|---|---|"]
    return lines + [f"| {n} | {c['alg1_ms_median']:.1f} | {c['steps_median']:.0f} | {c['ms_per_step_median']:.3f} | "
                    f"{c['converged_pct']:.1f} |" for n, c in costs.items()]


def summarise(rows):
    def stats(sub):
        if not sub:
            return None
        col = {k: np.array([r[k] for r in sub], dtype=float) for k in sub[0] if k not in ("family", "terrain")}
        return {"n": len(sub), "converged_pct": 100 * col["converged"].mean(),
                "steps_median": float(np.median(col["steps"])), "steps_p95": float(np.percentile(col["steps"], 95)),
                "dyaw_median": float(np.median(col["abs_dyaw_deg"])), "dyaw_p95": float(np.percentile(col["abs_dyaw_deg"], 95)),
                "dyaw_max": float(col["abs_dyaw_deg"].max()),
                "drift_p95_m": float(np.percentile(col["drift_xy_m"], 95)),
                "dangle_qs_median": float(np.median(col["dangle_qs_deg"])),
                "dangle_qs_p95": float(np.percentile(col["dangle_qs_deg"], 95)),
                "ms_median": float(np.median(col["ms"])), "ms_p95": float(np.percentile(col["ms"], 95))}

    families = list(dict.fromkeys(r["family"] for r in rows))
    out = {"all": stats(rows)}
    out.update({f: stats([r for r in rows if r["family"] == f]) for f in families})
    return out


def table(results: dict) -> list[str]:
    lines = ["| settings | terrain (n) | converged % | steps median / p95 | abs(dyaw) deg median / p95 / max | "
             "drift p95 cm | angle vs quasi-static deg median / p95 | ms per state median / p95 |",
             "|---|---|---|---|---|---|---|---|"]
    for name, fams in results.items():
        for fam, s in fams.items():
            lines.append(f"| {name} | {fam} ({s['n']}) | {s['converged_pct']:.1f} | {s['steps_median']:.0f} / "
                         f"{s['steps_p95']:.0f} | {s['dyaw_median']:.2f} / {s['dyaw_p95']:.2f} / {s['dyaw_max']:.1f} | "
                         f"{100 * s['drift_p95_m']:.1f} | {s['dangle_qs_median']:.3f} / {s['dangle_qs_p95']:.2f} | "
                         f"{s['ms_median']:.1f} / {s['ms_p95']:.0f} |")
    return lines


def _command() -> str:
    """The command line that ran this script, for the generated pages."""
    return " ".join(["python", "bench/friction_hold.py", *map(shlex.quote, sys.argv[1:])])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--candidates", nargs="+", default=list(CANDIDATES), help=f"names: 'mode noslip', 'mode elliptic', {', '.join(CANDIDATES)}")
    ap.add_argument("--subsample", type=int, default=None, help="about this many states (default: the whole suite)")
    ap.add_argument("--robot", default="talos")
    ap.add_argument("--out", default=None, help="write OUT.md and OUT.json")
    ap.add_argument("--cost-states", type=int, default=60, help="states of the step-cost run (0: skip it)")
    ap.add_argument("--cost-only", action="store_true",
                    help="only the step-cost run and the creep stairs case (OUT.md/.json: their tables)")
    args = ap.parse_args()
    robot = RobotModel.load(args.robot)
    if args.cost_only:
        costs = {name: step_cost(robot, candidate_settings(name), args.cost_states) for name in args.candidates}
        cases = {name: issue_case(robot, candidate_settings(name)) for name in args.candidates}
        lines = cost_table(costs, args.cost_states) + [""] + issue_table(cases)
        print("\n".join(lines))
        if args.out:
            Path(args.out).with_suffix(".md").write_text("\n".join([f"Generated by `{_command()}`.", ""] + lines) + "\n")
            Path(args.out).with_suffix(".json").write_text(json.dumps({"cost": costs, "issue_stairs": {
                n: {str(k): v for k, v in c.items()} for n, c in cases.items()}}, indent=1))
        return
    cases = _subsample(list(suite(robot, quick=False)), args.subsample)
    oracle = {label: assess_batch(terrain, robot, states) for _, label, terrain, states in cases}
    results, settings, costs = {}, {}, {}
    for name in args.candidates:
        changes = candidate_settings(name)
        settings[name] = {k: list(v) if isinstance(v, tuple) else v for k, v in changes.items()}
        results[name] = summarise(measure(cases, robot, changes, oracle))
        if args.cost_states:
            costs[name] = c = step_cost(robot, changes, args.cost_states)
            print(f"{name:28s} cost: Algorithm 1 {c['alg1_ms_median']:.1f} ms median, {c['steps_median']:.0f} steps, "
                  f"{c['ms_per_step_median']:.3f} ms/step", flush=True)
        s = results[name]["all"]
        print(f"{name:28s} n={s['n']:4d} converged {s['converged_pct']:5.1f} %  steps {s['steps_median']:4.0f}  "
              f"|dyaw| p95 {s['dyaw_p95']:5.2f} max {s['dyaw_max']:5.1f} deg  vs qs p95 {s['dangle_qs_p95']:5.2f} deg  "
              f"{s['ms_median']:5.1f} ms/state (median)", flush=True)
    lines = table(results)
    if costs:
        lines += [""] + cost_table(costs, args.cost_states)
    print("\n".join(lines))
    if args.out:
        out = Path(args.out)
        machine = {"processor": platform.processor() or platform.machine(), "cpu_count": os.cpu_count()}
        out.with_suffix(".json").write_text(json.dumps(
            {"robot": args.robot, "machine": machine, "settings": settings, "results": results, "cost": costs}, indent=1))
        out.with_suffix(".md").write_text("\n".join(
            [f"Generated by `{_command()}` (robot `{args.robot}`, machine {machine['processor']}, "
             f"{machine['cpu_count']} CPUs, 1 worker).", "", "Settings (changes to the baseline):", ""]
            + [f"- {n}: {json.dumps(s) if s else 'ContactSettings() as it is: elliptic cones, impratio 1, MuJoCo defaults otherwise'}"
               for n, s in settings.items()] + [""] + lines) + "\n")


if __name__ == "__main__":
    main()
