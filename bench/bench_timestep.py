"""Where the physics is stable in its timestep: the bound of `AssessOptions.timestep` (issue 15).

    python bench/bench_timestep.py

For each preset on a 15-degree plane, rough ground and a 0.2 m step, 12 states are settled at
timesteps of 0.005 (the reference), 0.015 (the paper's), 0.02, 0.03 and 0.05 s, and the largest
difference from the reference in z and pitch is printed with the count of valid rows. The options'
bound is set where the difference stays small on every terrain.
"""

from __future__ import annotations

import math
import platform
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

import tracktrav as tt  # noqa: E402
from tracktrav.options import AssessOptions  # noqa: E402
from tracktrav.robot import load_robot  # noqa: E402
from tracktrav.terrain import generators as g  # noqa: E402

TIMESTEPS = (0.005, 0.015, 0.02, 0.03, 0.05)


def main() -> None:
    terrains = {"plane 15 deg": g.plane(4.0, 0.05, slope=math.radians(15)),
                "rough 0.05 m": g.rough(4.0, 0.05, roughness=0.05, correlation_length=0.2, rng=1),
                "step 0.2 m": g.step(4.0, 0.05, height=0.2, position=0.3)}
    states = [[x, y, yaw] for x in (-0.3, 0.0, 0.3) for y in (-0.3, 0.3) for yaw in (0.0, 1.0)]
    print(f"machine: {platform.node()} ({platform.machine()}, {platform.processor() or 'cpu'}), "
          f"{len(states)} states per terrain, reference timestep {TIMESTEPS[0]} s")
    print(f"{'robot':6s} {'terrain':13s} {'timestep':>8s} {'valid':>6s} {'max|dz| m':>10s} {'max|dpitch| deg':>16s}")
    for robot in ("talos", "scout"):
        model = load_robot(robot)
        for name, terrain in terrains.items():
            reference = None
            for ts in TIMESTEPS:
                options = AssessOptions()
                object.__setattr__(options, "timestep", ts)  # past the bound on purpose
                b = tt.assess_many(terrain, model, states, method="physics", options=options, workers=1)
                if reference is None:
                    reference = b
                dz = np.nanmax(np.abs(b.z - reference.z))
                dp = np.degrees(np.nanmax(np.abs(b.pitch - reference.pitch)))
                print(f"{robot:6s} {name:13s} {ts:8.3f} {int(b.valid.sum()):3d}/{len(states):<2d} {dz:10.4f} "
                      f"{dp:16.2f}", flush=True)


if __name__ == "__main__":
    main()
