"""Benchmarks of the learning loop: prediction cost per state, and samples/s per engine and worker count.

    .venv/bin/python bench/bench_learn.py                  # everything, small counts
    .venv/bin/python bench/bench_learn.py --only predict
    .venv/bin/python bench/bench_learn.py --physics-samples 200 --qs-samples 1024 --repeats 3
    .venv/bin/python bench/bench_learn.py --only stages --stage-samples 5000 --workers 2   # where the time goes

Prints medians over ``--repeats`` runs and names the machine. Engine figures: ``samples/s`` is the
steady rate after the first chunk, and ``warm-up s`` the rest of the wall time (engine start-up:
process pool spawn or ``ray.init``, plus the first chunk's worker start, imports and JIT); what
5,000 samples cost is 5000 / rate + warm-up. Nothing here is a test.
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
import warnings

import numpy as np

import tracktrav
from tracktrav.learn import learn, predict
from tracktrav.learn.predict import OutOfRangeWarning
from tracktrav.learn.run import generate
from tracktrav.learn.window import WindowMeasurer
from tracktrav.terrain import generators

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _synthetic import synthetic_assess  # noqa: E402 - the closed-form stand-in of the tests


def machine() -> str:
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, {platform.platform()}"


def bench_predict(robot, repeats: int, n: int = 10_000) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        model = learn(robot, tmp, 600, evaluator=synthetic_assess, workers=1, figure=False).model
    terrain = generators.rough(20.0, 0.05, roughness=0.08, correlation_length=0.3, slope=math.radians(12), rng=1)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-9, 9, n), rng.uniform(-9, 9, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    warnings.simplefilter("ignore", OutOfRangeWarning)
    predict(model, terrain, x[:10], y[:10], yaw[:10])
    full, reuse, tables = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        predict(model, terrain, x, y, yaw)
        full.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        m = WindowMeasurer(terrain, model.window_half_size)
        tables.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        predict(model, terrain, x, y, yaw, measurer=m)
        reuse.append(time.perf_counter() - t0)
    print(f"predict, batch of {n} states on a {terrain.shape[1]}x{terrain.shape[0]} DEM, "
          f"{len(model.targets)} targets, degree <= {int(model.powers.sum(axis=1).max())}:")
    print(f"  with the summed-area tables built in the call: {statistics.median(full) / n * 1e6:8.2f} us/state")
    print(f"  tables built once ({statistics.median(tables) * 1e3:.1f} ms), then:  "
          f"{statistics.median(reuse) / n * 1e6:8.2f} us/state   (target <= 10 us/state)")


def bench_engine(robot, method: str, engine: str, workers: int, samples: int, repeats: int):
    """Median (steady samples/s, warm-up s) over ``repeats`` fresh runs."""
    rates, warmups = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            _, stats = generate(robot, tmp, samples, method=method, engine=engine, workers=workers,
                                chunk_size=max(4, samples // (8 * workers)) * workers)
            wall = time.perf_counter() - t0
        rate = stats.steady_samples_per_s
        rates.append(rate)
        warmups.append(wall - (stats.written - stats.first_chunk) / rate)
    return statistics.median(rates), statistics.median(warmups)


def bench_stages(robot, samples: int, workers: int, repeats: int) -> None:
    """`tracktrav learn --method quasistatic`'s data stage: wall time, samples/s and where the time goes
    (patch generation, features, solve, rows, writing; ms per sample after the first chunk)."""
    with tempfile.TemporaryDirectory() as tmp:  # compile / load the kernels once, outside the timing
        generate(robot, f"{tmp}/warm", 128, method="quasistatic", workers=1)
    walls, rates, stages = [], [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            _, stats = generate(robot, f"{tmp}/run", samples, method="quasistatic", workers=workers)
            walls.append(time.perf_counter() - t0)
        rates.append(stats.steady_samples_per_s)
        stages.append(stats.steady_stage_ms)
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"quasistatic data, {samples} samples, {workers} workers, median of {repeats} runs (load average {load}):")
    print(f"  wall {statistics.median(walls):.2f} s (engine start and the first chunk's warm-up included), "
          f"{samples / statistics.median(walls):.0f} samples/s; after the first chunk "
          f"{statistics.median(rates):.0f} samples/s")
    print("  ms per sample after the first chunk (worker stages summed over the workers): " + ", ".join(
        f"{k} {statistics.median(s[k] for s in stages):.3f}" for k in stages[0]))


def bench_engines(robot, methods: dict[str, int], engines, worker_counts, repeats: int) -> None:
    print(f"{'method':<12}{'engine':<8}{'workers':>8}{'samples':>9}{'samples/s':>12}{'warm-up s':>11}"
          f"{'5000 samples, s':>17}")
    for method, samples in methods.items():
        target = 10.0 if method == "physics" else 1.0
        for engine in engines:
            for workers in worker_counts:
                try:
                    rate, warmup = bench_engine(robot, method, engine, workers, samples, repeats)
                except tracktrav.TracktravError as exc:
                    print(f"{method:<12}{engine:<8}{workers:>8}  skipped: {exc}")
                    continue
                print(f"{method:<12}{engine:<8}{workers:>8}{samples:>9}{rate:>12.1f}{warmup:>11.1f}"
                      f"{5000 / rate + warmup:>17.1f}   (target <= {target:g} s)", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="talos")
    parser.add_argument("--only", choices=["predict", "engines", "stages"], default=None)
    parser.add_argument("--stage-samples", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--physics-samples", type=int, default=48)
    parser.add_argument("--qs-samples", type=int, default=128)
    parser.add_argument("--workers", type=int, nargs="+", default=sorted({1, os.cpu_count() or 1}))
    parser.add_argument("--engines", nargs="+", default=["local", "ray"])
    args = parser.parse_args()
    robot = tracktrav.RobotModel.load(args.robot)
    print(f"machine: {machine()}; Python {platform.python_version()}; robot {robot.name}")
    if args.only in (None, "predict"):
        bench_predict(robot, args.repeats)
    if args.only in (None, "stages"):
        bench_stages(robot, args.stage_samples, max(args.workers), args.repeats)
    if args.only in (None, "engines"):
        bench_engines(robot, {"quasistatic": args.qs_samples, "physics": args.physics_samples}, args.engines,
                      args.workers, args.repeats)


if __name__ == "__main__":
    main()
