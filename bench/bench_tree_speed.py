"""Speed of two source trees side by side: the same calls, each tree in its own process, alternating.

    python bench/bench_tree_speed.py OLD/src src [--rounds 3]

Per round and tree, one fresh process (its numba cache warm) measures, on a 6 m rough DEM with
talos: one `assess` (quasistatic, median of 300 states; physics, median of 20), `assess_many` of
2000 quasi-static states (median of 3) and of 120 physics states on 2 workers (median of 2). Prints
each round, then the median over the rounds per tree and the new tree's change, and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

ONE_SIDE = r"""
import json, time
import numpy as np
from tracktrav import RobotModel, assess, assess_many
from tracktrav.terrain import generators as gen
t = gen.rough(6.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
r = RobotModel.load("talos")
rng = np.random.default_rng(0)
st = np.column_stack([rng.uniform(-1.5, 1.5, 2000), rng.uniform(-1.5, 1.5, 2000), rng.uniform(-3, 3, 2000)])
assess_many(t, r, st[:8], method="quasistatic"); assess_many(t, r, st[:2], method="physics", workers=1)

def each(method, n):
    out = []
    for x, y, yaw in st[:n]:
        t0 = time.perf_counter(); assess(t, r, x, y, yaw, method=method); out.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(out))

def batch(method, n, repeats, **kw):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter(); assess_many(t, r, st[:n], method=method, **kw); out.append(time.perf_counter() - t0)
    return float(np.median(out))

print(json.dumps({"assess quasistatic, ms": each("quasistatic", 300), "assess physics, ms": each("physics", 20),
                  "assess_many 2000 quasistatic, s": batch("quasistatic", 2000, 3),
                  "assess_many 120 physics (2 workers), s": batch("physics", 120, 2, workers=2)}))
"""


def measure(src: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src.resolve())}
    p = subprocess.run([sys.executable, "-c", ONE_SIDE], env=env, capture_output=True, text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    print(f"{platform.platform()}, {os.cpu_count()} cores, load {os.getloadavg()}")
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for k in range(args.rounds):
        for side, src in (("old", args.old), ("new", args.new)):
            runs[side].append(measure(src))
            print(f"round {k + 1} {side}: " + ", ".join(f"{n} {v:.3f}" for n, v in runs[side][-1].items()))
    print(f"median of {args.rounds} rounds (load now {os.getloadavg()}):")
    for name in runs["old"][0]:
        old = float(np.median([r[name] for r in runs["old"]]))
        new = float(np.median([r[name] for r in runs["new"]]))
        print(f"  {name:<40} old {old:8.3f}  new {new:8.3f}  ({100 * (new / old - 1):+.1f} %)")


if __name__ == "__main__":
    main()
