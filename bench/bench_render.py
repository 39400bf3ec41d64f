"""Time of the pictures: one render of a stable state (OpenGL and matplotlib side by side, first
call of the process and later ones), the Fig. 4 stages, and the whole demo gallery.

The assessment itself is not timed here (bench_assess.py does it): each figure is the picture
alone, from an `Assessment` to the PNG on disk. The gallery is timed as `tracktrav demo` writes it
(nine states, their pictures, the contact sheet, Fig. 4 and Fig. 5), in a fresh process each run.

    python bench/bench_render.py [--runs 5]
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import tracktrav
from tracktrav.robot import load_robot
from tracktrav.terrain import generators
from tracktrav.viz.render import render_png, stages_png


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}, MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl')}; "
          f"medians of {args.runs} runs")
    robot = load_robot("talos")
    stairs = generators.stairs(4.0, 0.05, rise=0.17, run=0.29, count=5, start=0.3)
    a = tracktrav.assess(stairs, robot, 0.0, 0.0, math.radians(10))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for backend in ("opengl", "matplotlib"):
            first = render_png(stairs, robot, a, tmp / "first.png", backend=backend)
            later = [render_png(stairs, robot, a, tmp / "s.png", backend=backend).wall_ms / 1e3 for _ in range(args.runs)]
            stages = [stages_png(stairs, robot, a, tmp / "st.png", backend=backend).wall_ms / 1e3 for _ in range(args.runs)]
            print(f"{backend:>10}: render 960x640 first in process {first.wall_ms / 1e3:.3f} s, then median "
                  f"{statistics.median(later):.3f} s; Fig. 4 stages (6 panels) median {statistics.median(stages):.3f} s")
        gallery = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "tracktrav", "demo", "-o", str(tmp / "demo")], check=True,
                           stdout=subprocess.DEVNULL)
            gallery.append(time.perf_counter() - t0)
    print(f"demo gallery (tracktrav demo: 9 physics states, 12 pictures, new process): median "
          f"{statistics.median(gallery):.2f} s (min {min(gallery):.2f}, max {max(gallery):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
