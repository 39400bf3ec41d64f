"""Site maps by tiles: throughput of the ray engine vs the local engine, per-tile overhead, worker memory.

    python bench/bench_site_map.py                      # all three parts at the issue's sizes
    python bench/bench_site_map.py --size 10 --yaws 8   # a smaller throughput map (say so when quoting)
    python bench/bench_site_map.py --parts overhead,memory

1. throughput: a rough DEM of SIZE x SIZE m at RES m, YAWS headings; the local engine (today's map,
   one process, the kernel on every core) and the ray engine (a local Ray instance with CPUS CPUs,
   tiles of TILE cells) on the same machine, one after the other in this run, each after a warm-up.
2. overhead: maps of the same DEM with tiles of several sizes on Ray; per tile: task start (submit
   to start, measured on tiles with no state to solve: pure start + write), window read, result
   write (driver), compute; the fit overhead = a + b * cells and the tile size above which it is under
   5 % of the tile's compute; the projection for 32 machines from those figures.
3. memory: a synthetic 200 m x 200 m GeoTIFF DEM (0.05 m, 4000 x 4000 cells, 128 MB as float64),
   a few tiles of a sub-area mapped on a fresh Ray instance; each worker's peak RSS (getrusage),
   against the same tiles of a 20 m DEM.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np


def machine() -> str:
    return (f"{platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
            f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")


def ray_up(cpus: int):
    import ray

    if ray.is_initialized():
        ray.shutdown()
    t0 = time.perf_counter()
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
    return time.perf_counter() - t0


def dem(size: float, res: float):
    from tracktrav.terrain import generators

    return generators.rough(size, res, roughness=0.05, correlation_length=0.3, rng=np.random.default_rng(7))


def throughput(args, robot, tmp: Path) -> None:
    from tracktrav.maps import cost_map, site_map

    t = dem(args.size, args.res)
    small = dem(4.0, args.res)
    print(f"\n== throughput: {t.shape[0]} x {t.shape[1]} DEM ({args.size:g} m at {args.res:g} m), {args.yaws} yaws, "
          f"tile {args.tile}, ray with {args.cpus} CPUs")
    cost_map(small, robot, yaws=2)  # warm: the kernel loaded in this process
    t0 = time.perf_counter()
    cm = cost_map(t, robot, yaws=args.yaws)
    local_s = time.perf_counter() - t0
    states = int(cm.fits.sum()) * cm.n_yaw
    print(f"local engine : {states} states in {local_s:.1f} s = {states / local_s:,.0f} states/s")
    up = ray_up(args.cpus)
    t0 = time.perf_counter()
    site_map(small, robot, store=tmp / "warm.zarr", yaws=2, tile=max(args.tile // 2, 24), engine="ray")
    warm = time.perf_counter() - t0
    print(f"ray start    : {up:.1f} s; warm-up map (workers import tracktrav and load the kernel) {warm:.1f} s")
    t0 = time.perf_counter()
    run = site_map(t, robot, store=tmp / "ray.zarr", yaws=args.yaws, tile=args.tile, engine="ray")
    ray_s = time.perf_counter() - t0
    print(f"ray engine   : {states} states in {ray_s:.1f} s = {states / ray_s:,.0f} states/s "
          f"({run.solved} tiles; {100 * (ray_s / local_s - 1):+.1f} % time vs local; target within 10 %)")
    got = run.open().read()
    diff = max(float(np.nanmax(np.abs(cm.layers[n] - got.layers[n]))) for n in ("z", "G", "O", "A"))
    same = all(np.array_equal(cm.layers[n], got.layers[n], equal_nan=True) for n in cm.layers)
    print(f"ray vs local : valid identical {bool((cm.rest == got.rest).all())}; layers bit-identical {same}; "
          f"largest difference of z, G, O, A {diff:.2e}")
    if args.repeat > 1:  # alternate the two, so a change of the machine's load hits both alike
        times = {"local": [local_s], "ray": [ray_s]}
        for k in range(1, args.repeat):
            t0 = time.perf_counter()
            cost_map(t, robot, yaws=args.yaws)
            times["local"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            site_map(t, robot, store=tmp / f"ray{k}.zarr", yaws=args.yaws, tile=args.tile, engine="ray")
            times["ray"].append(time.perf_counter() - t0)
            print(f"  pair {k + 1}: local {times['local'][-1]:.1f} s, ray {times['ray'][-1]:.1f} s "
                  f"(load {os.getloadavg()[0]:.1f})")
        lo, ra = statistics.median(times["local"]), statistics.median(times["ray"])
        ratios = [r / q for q, r in zip(times["local"], times["ray"])]
        print(f"medians of {args.repeat} alternated pairs: local {lo:.1f} s ({states / lo:,.0f} states/s), ray {ra:.1f} s "
              f"({states / ra:,.0f} states/s); ray/local per pair {', '.join(f'{v:.2f}' for v in ratios)}, "
              f"median {statistics.median(ratios):.2f}")


def overhead(args, robot, tmp: Path) -> None:
    import ray

    from tracktrav.maps import site_map

    t = dem(args.overhead_size, args.res)
    if not ray.is_initialized():
        ray_up(args.cpus)
        site_map(dem(4.0, args.res), robot, store=tmp / "warm2.zarr", yaws=2, tile=24, engine="ray")
    print(f"\n== overhead per tile: {t.shape[0]} x {t.shape[1]} DEM ({args.overhead_size:g} m), {args.yaws} yaws, "
          f"ray with {args.cpus} CPUs (medians over tiles)")
    print(f"{'tile':>5} {'tiles':>5} {'states/tile':>11} {'start ms':>9} {'read ms':>8} {'write ms':>9} "
          f"{'compute s':>10} {'overhead %':>10} {'wall s':>7}")
    rows = []
    for tile in args.tiles:
        run = site_map(t, robot, store=tmp / f"o{tile}.zarr", yaws=args.yaws, tile=tile, engine="ray")
        full = [s for s in run.tiles if s["states"] > 0]
        empty = [s for s in run.tiles if s["states"] == 0]
        # start latency: from submit to start is queueing for all but the first wave; the first
        # wave's tiles (one per CPU) start on idle workers
        first = sorted(run.tiles, key=lambda s: s["latency_ms"])[:args.cpus]
        start = statistics.median(s["latency_ms"] for s in first) / 1e3  # s, as below
        read = statistics.median(s["read_ms"] for s in full) / 1e3
        write = statistics.median(s["write_ms"] for s in full) / 1e3
        per_state = statistics.median(s["solve_ms"] / s["states"] for s in full) / 1e3
        cells = tile * tile
        compute = per_state * cells * args.yaws
        over = start + read + write
        rows.append((cells, over, compute, write))
        print(f"{tile:>5} {run.plan.n_tiles:>5} {cells * args.yaws:>11} {1e3 * start:>9.1f} {1e3 * read:>8.1f} "
              f"{1e3 * write:>9.1f} {compute:>10.2f} {100 * over / compute:>10.1f} {run.wall_ms / 1e3:>7.1f}"
              + (f"  ({len(empty)} edge tiles with no state)" if empty else ""))
    cells = np.array([r[0] for r in rows], float)
    over = np.array([r[1] for r in rows])
    comp = np.array([r[2] for r in rows])
    b, a = np.polyfit(cells, over, 1) if len(rows) > 1 else (0.0, over[0])
    c = float(np.median(comp / cells))  # compute s per cell (all yaws)
    # overhead(n) / compute(n) = (a + b n) / (c n) < 0.05  <=>  n > a / (0.05 c - b)
    if 0.05 * c > b:
        n_min = a / (0.05 * c - b)
        side = int(np.ceil(np.sqrt(n_min)))
        print(f"fit: overhead = {1e3 * a:.1f} ms + {1e6 * b:.2f} us x cells; compute = {1e3 * c:.2f} ms x cells "
              f"({args.yaws} yaws): overhead < 5 % of compute above {n_min:.0f} cells, i.e. tiles of >= {side} x {side}")
    else:
        side = None
        print(f"fit: overhead grows as fast as compute (b={b:.3g} s/cell vs 5 % of {c:.3g}): no tile size keeps it < 5 %")
    # 32 machines of CPUS CPUs: each task pays start + read + compute on its worker; the driver writes every
    # tile in turn, so the driver saturates at 1 / write tiles per second
    tile = max(args.tile, side or args.tile)
    n = tile * tile
    wb, wa = np.polyfit(cells, [r[3] for r in rows], 1) if len(rows) > 1 else (0.0, rows[0][3])
    write = wa + wb * n
    task = (a + b * n - write) + c * n  # worker seconds per tile: start, read, compute (the driver writes)
    rate_cluster = 32 * args.cpus / task
    rate_driver = 1.0 / max(write, 1e-9)
    speedup = min(rate_cluster, rate_driver) * c * n
    print(f"projection, 32 machines x {args.cpus} CPUs, tiles of {tile} x {tile}: {rate_cluster:.1f} tiles/s from the "
          f"workers, driver writes {rate_driver:.1f} tiles/s; {speedup:.0f} x one CPU "
          f"({100 * speedup / (32 * args.cpus):.0f} % of linear); a 200 m x 200 m site at {args.res:g} m x "
          f"{args.yaws} yaws: {(200 / args.res) ** 2 * c / speedup / 60:.1f} min")


def write_big_geotiff(path: Path, size=200.0, res=0.05) -> None:
    """A synthetic DEM written block by block (this process never holds it whole)."""
    import rasterio
    from rasterio.windows import Window

    n = int(round(size / res)) + 1
    profile = dict(driver="GTiff", height=n, width=n, count=1, dtype="float64", nodata=np.nan, tiled=True,
                   blockxsize=256, blockysize=256, compress="deflate",
                   transform=rasterio.Affine(res, 0, -res / 2, 0, -res, (n - 1) * res + res / 2))
    with rasterio.open(path, "w", **profile) as ds:
        for r in range(0, n, 256):
            h = min(256, n - r)
            y = ((n - 1) - (r + np.arange(h)))[:, None] * res
            x = np.arange(n)[None, :] * res
            z = 0.3 * np.sin(x / 3.1) * np.cos(y / 4.7) + 0.05 * np.sin(x * 3.3 + y * 2.9)
            ds.write(z, 1, window=Window(0, r, n, h))


def memory(args, robot, tmp: Path) -> None:
    import ray

    from tracktrav.maps import site_map
    from tracktrav.terrain import Terrain

    big = tmp / "site200.tif"
    t0 = time.perf_counter()
    write_big_geotiff(big)
    print(f"\n== memory: synthetic 200 m x 200 m GeoTIFF at 0.05 m ({big.stat().st_size / 1e6:.0f} MB on disk, "
          f"written in {time.perf_counter() - t0:.1f} s), tiles of {args.mem_tile}, {args.mem_yaws} yaws, "
          f"{args.cpus} fresh Ray workers")
    sub = [(40 + i, 40 + j) for i in range(2) for j in range(2)]
    small = tmp / "site20.tif"
    Terrain(np.zeros((401, 401)) + np.linspace(0, 1, 401)[None], 0.05, (0.0, 0.0)).save(small)
    for name, path, only in (("20 m DEM", small, [(1, 1), (1, 2), (2, 1), (2, 2)]), ("200 m DEM", big, sub)):
        ray_up(args.cpus)  # fresh workers: their peak RSS is this map's
        run = site_map(path, robot, store=tmp / f"mem_{path.stem}.zarr", yaws=args.mem_yaws, tile=args.mem_tile,
                       engine="ray", only=only)
        peak = max(s["peak_rss_mb"] for s in run.tiles)
        print(f"{name:>10}: {run.solved} tiles of {args.mem_tile} x {args.mem_tile} cells, worker peak RSS "
              f"{peak:.0f} MB (largest over {len({s['pid'] for s in run.tiles})} workers); target < 1024 MB")
    ray.shutdown()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--size", type=float, default=20.0, help="throughput DEM side, m")
    p.add_argument("--res", type=float, default=0.05)
    p.add_argument("--yaws", type=int, default=16)
    p.add_argument("--tile", type=int, default=32)
    p.add_argument("--cpus", type=int, default=2)
    p.add_argument("--repeat", type=int, default=1, help="throughput: alternated local/ray pairs (medians)")
    p.add_argument("--overhead-size", type=float, default=6.4)
    p.add_argument("--tiles", type=lambda s: [int(v) for v in s.split(",")], default=[24, 32, 48, 64])
    p.add_argument("--mem-tile", type=int, default=64)
    p.add_argument("--mem-yaws", type=int, default=4)
    p.add_argument("--parts", default="throughput,overhead,memory")
    args = p.parse_args()
    from tracktrav import RobotModel

    robot = RobotModel.load("talos")
    print(machine())
    with tempfile.TemporaryDirectory(prefix="bench-site-") as tmp:
        parts = args.parts.split(",")
        if "throughput" in parts:
            throughput(args, robot, Path(tmp))
        if "overhead" in parts:
            overhead(args, robot, Path(tmp))
        if "memory" in parts:
            memory(args, robot, Path(tmp))
    print(machine())


if __name__ == "__main__":
    main()
