"""Point cloud -> DEM: accuracy and speed of binning and of the paper's one-class-SVM surface.

1. On grid_map's noisy plane (../shared/data/gridmap/plane_noisy.pcd, 56,423 points, noise std
   0.026 m): the RMS height error of each DEM from the points' least-squares plane, binning with
   max / mean / median and the SVM surface (mid and top of its zero-level shell), at 0.05 m.
2. A 1,000,000-point synthetic cloud (a 50 x 50 m rough slope) to a 0.05 m DEM by binning
   (target: <= 1 s), and the SVM path's time on the same cloud and on a robot-sized 5 x 5 m patch.

Run: .venv/bin/python bench/bench_reconstruction.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from tracktrav.terrain.clouds import dem_from_points
from tracktrav.terrain.io import load_points
from tracktrav.terrain.reconstruct import dem_from_points_svm

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}; medians of {args.repeats} runs")

    pcd = DATA / "gridmap" / "plane_noisy.pcd"
    if pcd.exists():
        pts = load_points(pcd)
        design = np.column_stack([pts[:, 0], pts[:, 1], np.ones(len(pts))])
        coef, *_ = np.linalg.lstsq(design, pts[:, 2], rcond=None)
        noise = float(np.std(pts[:, 2] - design @ coef))
        print(f"\nnoisy plane: {len(pts)} points, noise std {noise:.4f} m about the fitted plane; DEM at 0.05 m")
        print(f"{'method':28s} {'RMS error (m)':>14s} {'mean bias (m)':>14s} {'unknown':>8s} {'time (s)':>9s}")
        cases = [(f"bin {s}", lambda s=s: dem_from_points(pts, 0.05, statistic=s)) for s in ("max", "mean", "median")]
        cases += [(f"svm sigma={sg:g} {surf}", lambda sg=sg, surf=surf: dem_from_points_svm(
            pts, 0.05, sigma=sg, surface=surf, rng=0)) for sg in (0.2, 0.3) for surf in ("mid", "top")]
        dem_from_points_svm(pts[:500], 0.05, rng=0)  # warm up: imports of scikit-learn and scikit-image
        for name, fn in cases:
            t, d = timed(fn, args.repeats if name.startswith("bin") else max(1, args.repeats // 2))
            x, y = d.terrain.xy_grid()
            r = d.terrain.heights - (coef[0] * x + coef[1] * y + coef[2])
            print(f"{name:28s} {np.sqrt(np.nanmean(r ** 2)):14.4f} {np.nanmean(r):14.4f} "
                  f"{d.terrain.unknown_fraction:8.1%} {t:9.3f}")
    else:
        print(f"(skipping the noisy plane: {pcd} not found)")

    rng = np.random.default_rng(0)
    n = 1_000_000
    xy = rng.uniform(0, 50, size=(n, 2))
    z = 0.1 * xy[:, 0] + 0.2 * np.sin(xy[:, 1]) + rng.normal(0, 0.02, n)
    cloud = np.column_stack([xy, z])
    print(f"\n{n:,} points over 50 x 50 m -> 0.05 m DEM (1001 x 1001 cells)")
    for stat in ("max", "mean", "median"):
        t, d = timed(lambda: dem_from_points(cloud, 0.05, statistic=stat), args.repeats)
        print(f"  binning {stat:7s} {t:7.3f} s   ({'meets' if t <= 1.0 else 'MISSES'} the 1 s target)")
    t, d = timed(lambda: dem_from_points(cloud, 0.05, statistic="max", max_hole=0.15), args.repeats)
    print(f"  binning max + hole filling 0.15 m {t:7.3f} s")
    for sigma in (1.0, 2.0):
        t, d = timed(lambda: dem_from_points_svm(cloud, 0.05, sigma=sigma, rng=0), max(1, args.repeats // 2))
        print(f"  svm sigma {sigma:g} m (3000-point subsample, default time bounds) {t:7.3f} s, "
              f"{d.terrain.unknown_fraction:.1%} unknown")
    patch = cloud[(cloud[:, 0] < 5) & (cloud[:, 1] < 5)]
    t, d = timed(lambda: dem_from_points_svm(patch, 0.05, sigma=0.2, rng=0), max(1, args.repeats // 2))
    print(f"  svm sigma 0.2 m on a robot-sized 5 x 5 m patch ({len(patch):,} points) {t:7.3f} s, "
          f"{d.terrain.unknown_fraction:.1%} unknown")


if __name__ == "__main__":
    main()
