"""Whether two source trees give bit-identical quasi-static answers, printed (issue 21: "bit-identical
answers where the algorithms did not change").

Each side runs in its own process with its own ``PYTHONPATH``; both solve the workload of
bench/bench_quasistatic_compare.py (talos, 10 m x 10 m rough DEM at 0.05 m, ``--states`` random
states: pose, bogies, flippers, centre of mass, G, O, A, status, every contact) and a 3 m cost map
(4 yaws, every layer), and the arrays are compared with ``np.array_equal`` (NaN equal to NaN).

    .venv/bin/python bench/compare_arrays.py --old /tmp/old/src --new src [--states 3000]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

CHILD = """
import sys, numpy as np
from tracktrav.maps import cost_map
from tracktrav.pipeline import assess_many
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
robot = RobotModel.load("talos")
terrain = gen.rough(10.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1)
rng = np.random.default_rng(0)
x0, x1, y0, y1 = terrain.bounds
m = robot.reach + 0.2
n = int(sys.argv[2])
st = np.column_stack([rng.uniform(x0 + m, x1 - m, n), rng.uniform(y0 + m, y1 - m, n), rng.uniform(-np.pi, np.pi, n)])
b = assess_many(terrain, robot, st, method="quasistatic")
out = {k: np.asarray(getattr(b, k)) for k in ("x", "y", "z", "roll", "pitch", "yaw", "G", "O", "A", "flipper_angles",
                                              "bogie_angles", "com")}
out["status"] = np.array(b.status)
out["contacts"] = np.concatenate([np.asarray(c).reshape(-1, 3) for c in b.contacts])
cm = cost_map(gen.rough(3.0, 0.05, roughness=0.05, rng=np.random.default_rng(3)), robot, yaws=4)
out.update({"map_" + k: v for k, v in cm.layers.items()})
np.savez(sys.argv[1], **out)
"""


def _run(src: str, path: str, states: int) -> None:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
    subprocess.run([sys.executable, "-c", CHILD, path, str(states)], env=env, check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", required=True)
    ap.add_argument("--new", default="src")
    ap.add_argument("--states", type=int, default=3000)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = [os.path.join(tmp, f"{side}.npz") for side in ("old", "new")]
        for src, path in zip((args.old, args.new), paths):
            _run(src, path, args.states)
        a, b = np.load(paths[0]), np.load(paths[1])
        differ = [k for k in a.files if not np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f")]
    print(f"{len(a.files)} arrays compared ({args.states} states, a 3 m map of 4 yaws): "
          + ("all bit-identical" if not differ else "differing: " + ", ".join(differ)))


if __name__ == "__main__":
    main()
