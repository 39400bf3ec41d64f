"""ROS bags in and out: how long a DEM takes to become a GridMap bag and back, and a real scan to
come out of a PointCloud2 bag.

1. A 1000 x 1000-cell DEM (0.05 m, 10 % unknown) with two extra layers written as one GridMap to
   a ROS 1 .bag, a ROS 2 .mcap and a ROS 2 sqlite3 folder, then read back into a DEM.
2. The real MARV scan (../shared/data/monoforce, 131,072 points, 128 x 1024) as an organised
   PointCloud2 in a ROS 1 bag: decoding the message to points.

Run: .venv/bin/python bench/bench_ros.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from tracktrav.terrain import Terrain
from tracktrav.terrain.io.ros.bags import OutMessage, write_bag
from tracktrav.terrain.io.ros.dems import (dem_from_gridmap, points_from_bag_message, read_bag_message,
                                           write_dem_bag)
from tracktrav.terrain.io.ros.types import POINTCLOUD2, typestore

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def timed(fn, repeats, before=None):
    times, out = [], None
    for _ in range(repeats):
        if before is not None:
            before()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def remove(path: Path):
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def scan_message(cloud):
    T = typestore(1).types
    kinds = {"f4": 7, "u4": 6, "u2": 4}
    fields = [T["sensor_msgs/msg/PointField"](name=n, offset=cloud.dtype.fields[n][1],
                                              datatype=kinds[cloud.dtype.fields[n][0].str[1:]], count=1)
              for n in cloud.dtype.names]
    header = T["std_msgs/msg/Header"](seq=0, stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
                                      frame_id="os_sensor")
    step = cloud.dtype.itemsize
    return T[POINTCLOUD2](header=header, height=128, width=1024, fields=fields, is_bigendian=False, point_step=step,
                          row_step=step * 1024, data=np.frombuffer(cloud.tobytes(), np.uint8), is_dense=False)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"python {platform.python_version()}; medians of {args.repeats} runs")
    rng = np.random.default_rng(0)
    heights = rng.normal(0, 0.2, (1000, 1000)).astype(np.float32).astype(float)
    heights[rng.random(heights.shape) < 0.1] = np.nan
    dem = Terrain(heights, 0.05, (-25.0, -25.0))
    layers = {"counts": rng.integers(0, 9, heights.shape), "variance": rng.random(heights.shape)}
    tmp = Path(tempfile.mkdtemp())
    try:
        print(f"\nDEM {dem.shape[0]} x {dem.shape[1]} cells + 2 layers -> one GridMap -> DEM")
        print(f"{'bag':22s} {'write (s)':>10s} {'read (s)':>10s} {'size (MB)':>10s} {'exact':>6s}")
        for name in ("dem.bag", "dem.mcap", "dem_folder"):
            path = tmp / name
            t_write, _ = timed(lambda: write_dem_bag(path, dem, layers), args.repeats, before=lambda: remove(path))
            t_read, got = timed(lambda: dem_from_gridmap(read_bag_message(path, "/grid_map")), args.repeats)
            size = sum(p.stat().st_size for p in ([path] if path.is_file() else path.iterdir()))
            exact = np.array_equal(got.dem.terrain.heights, dem.heights, equal_nan=True)
            print(f"{name:22s} {t_write:10.3f} {t_read:10.3f} {size / 1e6:10.1f} {str(exact):>6s}")
        scan = DATA / "monoforce" / "marv_lidar_scan.npz"
        if scan.exists():
            with np.load(scan) as data:
                cloud = data["cloud"]
            bag = write_bag(tmp / "scan.bag", [OutMessage("/points", POINTCLOUD2, scan_message(cloud), 10**9)])
            t_read, picked = timed(lambda: read_bag_message(bag, "/points"), args.repeats)
            t_decode, pts = timed(lambda: points_from_bag_message(picked), args.repeats)
            print(f"\nMARV scan as PointCloud2 ({len(cloud)} points, {cloud.dtype.itemsize} B each): read the message "
                  f"{t_read:.3f} s, decode to {len(pts)} finite points {t_decode:.4f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
