"""Are the answers of two source trees the same? Runs the same `tracktrav assess --json`, `map` and
`plan` commands with each tree first on the path and compares what they wrote: the assess JSON
without `timings_ms`, every array of the map `.npz` bit for bit (NaN equal to NaN), the plan JSON
without its timings, and the one-line errors of states off the map.

    git worktree add /tmp/old <commit>     # or: git archive <commit> src | tar -x -C /tmp/old
    python bench/compare_answers.py /tmp/old/src src

Prints one line per output and a total; exits 1 when any differs. Takes about 2 minutes on 2 cores
(most of it the numba compilation of each tree, once).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

STATES = ((0.0, 0.0, 0.0), (0.3, -0.2, 30.0), (0.1, 0.4, 120.0), (0.05, 0.0, 10.0))
METHODS = ("quasistatic", "physics")
TIMING_KEYS = ("timings_ms", "seconds")


def commands(terrains: dict[str, Path], out: Path) -> list[tuple[str, list[str]]]:
    """(output file, tracktrav arguments) of every run."""
    runs = []
    for name, dem in terrains.items():
        for method in METHODS:
            for x, y, yaw in STATES:
                runs.append((f"assess_{name}_{method}_{x}_{y}_{yaw}.json",
                             ["assess", str(dem), "--robot", "talos", "--x", str(x), "--y", str(y), "--yaw", str(yaw),
                              "--method", method, "--json"]))
            runs.append((f"off_{name}_{method}.err", ["assess", str(dem), "--robot", "talos", "--x", "1.75", "--y", "0",
                                                      "--method", method, "--json"]))
    runs.append(("map_q.npz", ["map", str(terrains["rough"]), "--robot", "talos", "--yaws", "4", "--stride", "4",
                               "--no-png", "--no-tif", "-o", str(out / "map_q.npz")]))
    runs.append(("map_p.npz", ["map", str(terrains["step"]), "--robot", "talos", "--yaws", "2", "--stride", "12",
                               "--method", "physics", "--workers", "2", "--no-png", "--no-tif", "-o",
                               str(out / "map_p.npz")]))
    runs.append(("plan_q.json", ["plan", str(terrains["rough"]), "--robot", "talos", "--start=-1,-1,0", "--goal", "1,1",
                                 "--headings", "16", "-o", str(out / "plan_q.json")]))
    return runs


def run_tree(src: Path, terrains: dict[str, Path], out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "PYTHONPATH": str(src.resolve())}
    for name, args in commands(terrains, out):
        p = subprocess.run([sys.executable, "-m", "tracktrav", *args], env=env, capture_output=True, text=True)
        if name.endswith(".json") and name.startswith("assess"):
            (out / name).write_text(p.stdout)
        elif name.endswith(".err"):
            (out / name).write_text(f"{p.returncode} {p.stderr.strip()}")


def _strip(d):
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in TIMING_KEYS}
    return d


def same(a: Path, b: Path) -> bool:
    if a.suffix == ".npz":
        x, y = np.load(a), np.load(b)
        return sorted(x.files) == sorted(y.files) and all(
            np.array_equal(x[k], y[k], equal_nan=x[k].dtype.kind == "f") for k in x.files)
    if a.suffix == ".json":
        return _strip(json.loads(a.read_text())) == _strip(json.loads(b.read_text()))
    return a.read_text() == b.read_text()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the old tree's src/ folder")
    parser.add_argument("new", type=Path, help="the new tree's src/ folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        terrains = {"rough": tmp / "rough.npz", "step": tmp / "step.npz"}
        env = {**os.environ, "PYTHONPATH": str(args.old.resolve())}
        for kind, path in terrains.items():
            extra = ["--height", "0.15"] if kind == "step" else []
            subprocess.run([sys.executable, "-m", "tracktrav", "terrain", "make", kind, "--size", "4", *extra, "-o",
                            str(path)], env=env, check=True, capture_output=True)
        run_tree(args.old, terrains, tmp / "old")
        run_tree(args.new, terrains, tmp / "new")
        differ = 0
        files = sorted((tmp / "old").iterdir())
        for f in files:
            ok = same(f, tmp / "new" / f.name)
            differ += not ok
            print(f"{'same  ' if ok else 'DIFFER'} {f.name}")
        print(f"{len(files)} outputs compared, {differ} differ")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
