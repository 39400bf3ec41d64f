"""Speed of `tracktrav predict --map`: the learnt model over a whole DEM (target >= 1,000,000 cells/s).

    .venv/bin/python bench/bench_predict_map.py                 # 20 m DEM at 0.05 m, 8 yaws, 5 runs
    .venv/bin/python bench/bench_predict_map.py --size 10 --yaws 16 --repeats 7

A *cell* here is one cell of a map layer, i.e. one state (x, y, yaw): the map has rows x cols x yaws
of them. Timed, per run (medians printed): the summed-area tables of the DEM, `predict_map` (window
features, envelope, the model and its band at every state, the layers and their summaries over
yaw), and writing the `.npz` apart. The model is a 600-sample one (the closed-form stand-in of tests/_synthetic.py): the cost of a
prediction depends on the model's shape (17 inputs, degree <= 2, the targets), not on its data.
Prints the machine and its load average (the machine may be shared: the CPU time of this process, all
threads, says what the work costs whatever the load). Nothing here is a test.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba

import tracktrav
from tracktrav.learn import learn
from tracktrav.learn.predict_map import predict_map
from tracktrav.learn.window import WindowMeasurer
from tracktrav.terrain import generators

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _synthetic import synthetic_assess  # noqa: E402 - the closed-form stand-in of the tests


def machine() -> str:
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores ({numba.get_num_threads()} numba "
            f"threads), {platform.platform()}, Python {platform.python_version()}; load average {load}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--size", type=float, default=20.0, help="side of the square DEM, m")
    parser.add_argument("--resolution", type=float, default=0.05)
    parser.add_argument("--yaws", type=int, default=8)
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    robot = tracktrav.RobotModel.load(args.robot)
    with tempfile.TemporaryDirectory() as tmp:
        model = learn(robot, f"{tmp}/m", 600, evaluator=synthetic_assess, workers=1, figure=False, ceiling_groups=0).model
        terrain = generators.rough(args.size, args.resolution, roughness=0.08, correlation_length=0.3,
                                   slope=math.radians(12), rng=1)
        predict_map(model, terrain, yaws=2, stride=max(8, args.stride))  # compile / load the kernels
        tables, maps, writes, cpu = [], [], [], []
        for _ in range(args.repeats):
            c0 = time.process_time()
            t0 = time.perf_counter()
            measurer = WindowMeasurer(terrain, model.window_half_size)
            t1 = time.perf_counter()
            cm = predict_map(model, terrain, yaws=args.yaws, stride=args.stride, measurer=measurer)
            t2 = time.perf_counter()
            cpu.append(time.process_time() - c0)
            cm.save(f"{tmp}/map.npz")
            t3 = time.perf_counter()
            tables.append(t1 - t0)
            maps.append(t2 - t1)
            writes.append(t3 - t2)
    states = int(cm.fits.sum()) * cm.n_yaw
    compute = statistics.median(a + b for a, b in zip(tables, maps))
    print(f"machine: {machine()}")
    print(f"robot {robot.name}; DEM {terrain.shape[1]} x {terrain.shape[0]} cells at {args.resolution:g} m; map "
          f"{cm.shape[1]} x {cm.shape[0]} cells (stride {args.stride}) x {cm.n_yaw} yaws; {states:,} states where "
          f"the window fits; {len(model.targets)} targets; median of {args.repeats} runs")
    print(f"  summed-area tables        {statistics.median(tables) * 1e3:9.1f} ms")
    print(f"  predict_map               {statistics.median(maps) * 1e3:9.1f} ms")
    print(f"  features + prediction     {states / compute:12,.0f} cells (states) per second   (target >= 1,000,000)")
    print(f"                            {int(cm.fits.sum()) / compute:12,.0f} map cells (x, y; all {cm.n_yaw} yaws) "
          "per second")
    print(f"  CPU time (all threads)    {statistics.median(cpu) * 1e3:9.1f} ms: {states / statistics.median(cpu):12,.0f} "
          "states per CPU-second (what a shared machine's load does not change)")
    print(f"  writing the .npz          {statistics.median(writes) * 1e3:9.1f} ms (not counted above)")


if __name__ == "__main__":
    main()
