"""Site maps by tiles (`maps.site`): plans, windows, the store, and the ray engine on a real local Ray.

One Ray instance (2 CPUs) serves the whole module, as in test_learn_engines.py; the quasi-static
kernel is the real one. The maps are small (3-4 m at 0.05 m, 2 yaws) and tiles of 17 cells, the
smallest the talos halo allows, so a map spans several tiles, edge tiles included.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tracktrav import InputError, RobotModel, Terrain
from tracktrav.cli import main
from tracktrav.maps import CostMap, cost_map, map_grid, site_map
from tracktrav.maps.sources import DemGeometry, GeoTiffSource, window_terrain
from tracktrav.maps.store import SiteMap
from tracktrav.maps.tiles import halo_cells, plan_tiles
from tracktrav.options import AssessOptions
from tracktrav.terrain import generators
from tracktrav.terrain.surface import SLOPE_BLOCK

TILE = 17  # = the talos halo at 0.05 m: the smallest tile allowed
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def dem():
    return generators.rough(3.0, 0.05, roughness=0.05, rng=np.random.default_rng(3))  # 61 x 61 cells


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray")
    pytest.importorskip("zarr")
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    if started:
        ray.shutdown()


def same_maps(a: CostMap, b: CostMap) -> None:
    """Bit for bit: every layer and summary (NaN where NaN), validity, and each state's reason text."""
    assert a.shape == b.shape and np.array_equal(a.yaws, b.yaws) and np.array_equal(a.origin, b.origin)
    for name in a.layers:
        np.testing.assert_array_equal(a.layers[name], b.layers[name], err_msg=name)
    for name in a.summary:
        np.testing.assert_array_equal(a.summary[name], b.summary[name], err_msg=name)
    np.testing.assert_array_equal(a.rest, b.rest)
    np.testing.assert_array_equal(a.fits, b.fits)
    np.testing.assert_array_equal(np.array(a.reasons)[a.reason_code], np.array(b.reasons)[b.reason_code])


# ---------------------------------------------------------------- plans and windows (no Ray)
def test_tiles_cover_the_map_and_windows_hold_the_halo_on_slope_blocks(talos, dem):
    opts = AssessOptions()
    grid = map_grid(dem, talos, 1, opts)
    plan = plan_tiles(grid, dem.shape, dem.resolution, talos.reach, opts, TILE)
    halo = halo_cells(dem.resolution, talos.reach, opts.patch_margin)
    assert halo == TILE == plan.halo
    assert plan.layout == (4, 4) and plan.n_tiles == 16
    covered = np.zeros(grid.shape, int)
    for t in plan.tiles:
        covered[t.rows[0]:t.rows[1], t.cols[0]:t.cols[1]] += 1
        if t.n_fit:
            i0, i1, j0, j1 = t.window
            assert i0 % SLOPE_BLOCK == 0 and j0 % SLOPE_BLOCK == 0
            assert i0 <= t.fit_rows[0] - halo - 1 or i0 == 0
            assert i1 >= t.fit_rows[1] - 1 + halo + 2 or i1 == dem.shape[0]
            assert j1 >= t.fit_cols[1] - 1 + halo + 2 or j1 == dem.shape[1]
    assert (covered == 1).all()
    edge = [t for t in plan.tiles if t.index[0] == 3]  # the last row of tiles: cut short, nothing fits
    assert all(t.shape[0] == 61 - 3 * TILE and t.n_fit == 0 for t in edge)


def test_tile_smaller_than_the_halo_is_one_line(talos, dem):
    grid = map_grid(dem, talos, 1, AssessOptions())
    with pytest.raises(InputError, match=r"^tile of 4 map cells .* smaller than the halo .*: use --tile >= 17$"):
        plan_tiles(grid, dem.shape, dem.resolution, talos.reach, AssessOptions(), 4)
    grid2 = map_grid(dem, talos, 2, AssessOptions())
    with pytest.raises(InputError, match=r"use --tile >= 9$"):  # at stride 2, map cells are two DEM cells
        plan_tiles(grid2, dem.shape, dem.resolution, talos.reach, AssessOptions(), 8)


def test_geotiff_windows_equal_the_loaded_dem(tmp_path, dem):
    pytest.importorskip("rasterio")
    h = np.array(dem.heights)
    h[10:14, 30:50] = np.nan
    path = tmp_path / "dem.tif"
    Terrain(h, dem.resolution, dem.origin).save(path)
    whole = Terrain.load(path)
    src = GeoTiffSource(path)
    assert src.geometry.shape == whole.shape and np.array_equal(src.geometry.origin, whole.origin)
    np.testing.assert_array_equal(src.read((8, 33, 24, 61)), whole.heights[8:33, 24:61])


@pytest.mark.slow  # the kernel's first call in the module
def test_a_window_with_no_known_cell_answers_unknown_terrain(talos):
    from tracktrav import assess_many

    geometry = DemGeometry((200, 200), 0.05, (0.0, 0.0))
    t = window_terrain(np.full((40, 40), np.nan), geometry, (8, 48, 16, 56))
    assert t.origin.tolist() == [16 * 0.05, 8 * 0.05] and np.isnan(t.heights).sum() == 40 * 40 - 1
    batch = assess_many(t, talos, [[t.origin[0] + 20 * 0.05, t.origin[1] + 20 * 0.05, 0.0]], method="quasistatic")
    assert not batch.valid[0] and batch.reason[0].startswith("unknown terrain")


@pytest.mark.slow  # two quasi-static maps of 1,458 states
def test_tiles_equal_the_map_in_one_piece_bit_for_bit(talos, dem):
    """Each tile's window keeps the DEM's frame (origin and offset), so every lookup computes the
    whole DEM's floats: far from the world's origin (where a window's own origin would round
    differently), in tiles whose windows start away from the DEM's first cell, next to tile borders."""
    pytest.importorskip("zarr")
    far = Terrain(dem.heights, dem.resolution, (481234.567, 5712345.891))  # UTM-sized coordinates
    whole = cost_map(far, talos, yaws=2)
    tiled = cost_map(far, talos, yaws=2, tile=TILE)
    plan = plan_tiles(map_grid(far, talos, 1, AssessOptions()), far.shape, far.resolution, talos.reach,
                      AssessOptions(), TILE)
    assert any(t.n_fit and t.window[0] > 0 and t.window[2] > 0 for t in plan.tiles)
    assert tiled.fits[2 * TILE - 1:2 * TILE + 1, TILE:2 * TILE + 1].all()  # both sides of a border
    assert tiled.rest.sum() > 1000
    same_maps(whole, tiled)


def test_a_window_in_the_dem_frame_reads_the_whole_dem(dem):
    far = Terrain(dem.heights, dem.resolution, (481234.567, 5712345.891))
    geometry = DemGeometry(far.shape, far.resolution, (float(far.origin[0]), float(far.origin[1])))
    w = window_terrain(far.heights[16:48, 8:40], geometry, (16, 48, 8, 40))
    assert w.frame == (geometry.origin, (16, 8)) and np.array_equal(w.origin, far.origin + 0.05 * np.array([8, 16]))
    rng = np.random.default_rng(0)
    x = w.origin[0] + rng.uniform(0, 31 * 0.05, 500)
    y = w.origin[1] + rng.uniform(0, 31 * 0.05, 500)
    np.testing.assert_array_equal(w.height_at(x, y), far.height_at(x, y))
    np.testing.assert_array_equal(np.array(w.gradient_at(x, y)), np.array(far.gradient_at(x, y)))
    np.testing.assert_array_equal(w.xy_grid()[0], far.xy_grid()[0][16:48, 8:40])
    cx, cy = w.origin + 0.77
    c_w, c_f = w.crop(cx, cy, 0.3), far.crop(cx, cy, 0.3)
    assert np.array_equal(c_w.origin, c_f.origin) and np.array_equal(c_w.heights, c_f.heights)
    with pytest.raises(InputError, match="is not cell"):
        Terrain(w.heights, w.resolution, w.origin + 1e-9, grid_origin=geometry.origin, grid_offset=(16, 8))


# ---------------------------------------------------------------- the engines on a real local Ray
@pytest.mark.slow
def test_ray_equals_local_on_a_multi_tile_map_with_edge_tiles(talos, dem, ray_instance, tmp_path):
    untiled = cost_map(dem, talos, yaws=2)
    local = cost_map(dem, talos, yaws=2, tile=TILE)
    run = site_map(dem, talos, store=tmp_path / "m.zarr", yaws=2, tile=TILE, engine="ray")
    assert run.solved == 16 and run.skipped == 0
    ray_map = run.open()
    assert (ray_map.tiles_done == 1).all()  # 0 lost, 0 duplicated
    same_maps(local, ray_map.read())
    same_maps(local, CostMap.load(tmp_path / "m.zarr"))
    # tiles 1 and 2 of each axis hold states, and states next to their border read the other's cells
    assert local.fits[2 * TILE - 1:2 * TILE + 1, TILE:2 * TILE + 1].all()
    # every window keeps the DEM's frame: bit for bit the single-process map (the halo holds every
    # cell and slope block a state reads)
    same_maps(untiled, local)
    # from a GeoTIFF, each task reading its window through rasterio: the map of the loaded DEM (whose
    # origin comes back from the file's geotransform within an ulp of the original)
    pytest.importorskip("rasterio")
    dem.save(tmp_path / "dem.tif")
    from_tif = site_map(tmp_path / "dem.tif", talos, store=tmp_path / "t.zarr", yaws=2, tile=TILE, engine="ray")
    same_maps(cost_map(Terrain.load(tmp_path / "dem.tif"), talos, yaws=2, tile=TILE), from_tif.open().read())
    # a window read lazily: only its cells, at its own origin
    w = CostMap.load(tmp_path / "m.zarr", rows=(20, 30), cols=(25, 40))
    assert w.shape == (10, 15) and np.allclose(w.origin, dem.origin + 0.05 * np.array([25, 20]))
    np.testing.assert_array_equal(w.layers["G"], local.layers["G"][:, 20:30, 25:40])


@pytest.mark.slow
def test_unknown_cells_across_a_tile_border(talos, dem, ray_instance, tmp_path):
    h = np.array(dem.heights)
    h[32:37, 40:45] = np.nan  # across the border of tile rows 1 and 2 (map row 34)
    t = Terrain(h, dem.resolution, dem.origin)
    local = cost_map(t, talos, yaws=2, tile=TILE)
    run = site_map(t, talos, store=tmp_path / "u.zarr", yaws=2, tile=TILE, engine="ray")
    got = run.open().read()
    same_maps(local, got)
    text = np.array(got.reasons)[got.reason_code]
    unknown = np.char.startswith(text, "unknown terrain")
    assert unknown[:, 2 * TILE - 3:2 * TILE, :].any() and unknown[:, 2 * TILE:2 * TILE + 3, :].any()
    assert got.rest.any()


def _parent(pid: int) -> int:
    with open(f"/proc/{pid}/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("PPid:"))


def _ray_tile_pids() -> list[int]:
    """Workers of this module's Ray instance (children of its raylet, a child of this process) running a tile."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    if f.read().startswith(b"ray::tracktrav_site_tile") and _parent(_parent(int(d))) == os.getpid():
                        out.append(int(d))
            except (OSError, StopIteration):
                pass
    return out


@pytest.mark.slow
def test_a_worker_killed_mid_task_has_its_task_retried(talos, dem, ray_instance, tmp_path):
    local = cost_map(dem, talos, yaws=2, tile=TILE)
    killed = []

    def kill_one():
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            pids = _ray_tile_pids()
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.01)

    watcher = threading.Thread(target=kill_one, daemon=True)
    watcher.start()
    run = site_map(dem, talos, store=tmp_path / "k.zarr", yaws=2, tile=TILE, engine="ray")
    watcher.join(timeout=1)
    assert killed, "no tile task was seen running"
    assert killed[0] not in {s["pid"] for s in run.tiles}  # its tile was solved again by another worker
    assert run.solved == 16 and (run.open().tiles_done == 1).all()
    same_maps(local, run.open().read())


@pytest.mark.slow
def test_driver_killed_then_rerun_solves_only_the_missing_tiles(talos, ray_instance, tmp_path):
    t = generators.rough(4.0, 0.05, roughness=0.05, rng=np.random.default_rng(4))  # 81 x 81: 5 x 5 tiles
    path = tmp_path / "dem.npz"
    t.save(path)
    opts = AssessOptions()
    plan = plan_tiles(map_grid(t, talos, 1, opts), t.shape, t.resolution, talos.reach, opts, TILE)
    solving = np.zeros(plan.layout, bool)
    for tile in plan.tiles:
        solving[tile.index] = tile.n_fit > 0
    assert plan.n_tiles == 25 and solving.sum() == 9
    reference = cost_map(t, talos, yaws=2, tile=TILE)
    out = tmp_path / "site.zarr"
    address = ray_instance.get_runtime_context().gcs_address
    cmd = [sys.executable, "-m", "tracktrav", "map", str(path), "--robot", "talos", "--yaws", "2", "--tile", str(TILE),
           "--engine", "ray", "--address", address, "-o", str(out), "--no-png"]
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and (SiteMap(out).tiles_done[solving] > 0).any():
                break  # one tile with states is recorded (the 16 with none are instant)
            time.sleep(0.05)
        assert proc.poll() is None, "the map finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    before = SiteMap(out).tiles_done
    assert 0 < (before[solving] > 0).sum() < 9 and (before <= 1).all()
    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    missing = int((before == 0).sum())
    assert f"{missing} solved now" in rerun.stdout and f"{25 - missing} already done" in rerun.stdout
    assert "map (tiles)" in rerun.stderr and "25/25" in rerun.stderr  # the bar counts tiles
    after = SiteMap(out)
    assert (after.tiles_done == 1).all()  # 0 lost, 0 duplicated
    same_maps(reference, after.read())


# ---------------------------------------------------------------- bad input: one line, exit 2
def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_tile_smaller_than_the_halo(capsys, tmp_path, dem):
    dem.save(tmp_path / "d.npz")
    code, _, err = run_cli(capsys, "map", tmp_path / "d.npz", "--robot", "talos", "--tile", 4, "-o", tmp_path / "m.zarr")
    assert code == 2 and err.count("\n") == 1 and "use --tile >= 17" in err


def test_cli_unreachable_ray_address_fails_fast(capsys, tmp_path, dem):
    pytest.importorskip("ray")
    dem.save(tmp_path / "d.npz")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    start = time.monotonic()
    code, _, err = run_cli(capsys, "map", tmp_path / "d.npz", "--robot", "talos", "--engine", "ray", "--address",
                           f"127.0.0.1:{port}", "-o", tmp_path / "m.zarr")
    assert code == 2 and err.count("\n") == 1 and time.monotonic() - start < 10
    assert f"cannot reach the Ray cluster at '127.0.0.1:{port}'" in err and "ray start --head" in err
    code, _, err = run_cli(capsys, "map", tmp_path / "d.npz", "--robot", "talos", "--address", "127.0.0.1:1",
                           "-o", tmp_path / "m.zarr")
    assert code == 2 and "--address applies to the ray engine only" in err


def test_cli_store_of_another_map_is_refused(capsys, tmp_path, dem, talos):
    pytest.importorskip("zarr")
    dem.save(tmp_path / "d.npz")
    store = tmp_path / "m.zarr"
    site_map(dem, talos, store=store, yaws=2, tile=TILE, only=[])  # the store of a 2-yaw map, nothing solved
    code, _, err = run_cli(capsys, "map", tmp_path / "d.npz", "--robot", "talos", "--yaws", 4, "--tile", TILE,
                           "-o", store)
    assert code == 2 and err.count("\n") == 1
    assert "holds a map of 61 x 61 cells x 2 yaws in tiles of 17; this run makes 61 x 61 x 4" in err
    assert "--restart" in err
    (tmp_path / "other.zarr").mkdir()
    code, _, err = run_cli(capsys, "map", tmp_path / "d.npz", "--robot", "talos", "-o", tmp_path / "other.zarr")
    assert code == 2 and "is not a tracktrav site map" in err


@pytest.mark.slow
def test_cli_local_tiles_to_a_store_with_overview_and_to_npz(capsys, tmp_path, dem, talos):
    pytest.importorskip("zarr")
    pytest.importorskip("matplotlib")
    dem.save(tmp_path / "d.npz")
    args = ("--robot", "talos", "--yaws", 1, "--stride", 2, "--tile", 9)
    code, out, err = run_cli(capsys, "map", tmp_path / "d.npz", *args, "-o", tmp_path / "m.zarr")
    assert code == 0, err
    assert "16 tiles of 9 cells (halo 17 DEM cells): 16 solved now" in out and "map (tiles)" in err and "16/16" in err
    assert all((tmp_path / f"m_{c}.png").is_file() for c in "GOA") and "(overview)" in out
    expected = cost_map(dem, talos, yaws=1, stride=2, tile=9)
    same_maps(expected, CostMap.load(tmp_path / "m.zarr"))
    code, out, err = run_cli(capsys, "map", tmp_path / "d.npz", *args, "-o", tmp_path / "m.npz", "--no-png", "--no-tif")
    assert code == 0, err
    assert not (tmp_path / "m.tiles.zarr").exists()  # the sidecar store is gone once the .npz is written
    same_maps(expected, CostMap.load(tmp_path / "m.npz"))


@pytest.mark.slow
def test_physics_on_ray_equals_physics_by_local_tiles(talos, ray_instance, tmp_path):
    t = generators.rough(2.6, 0.05, roughness=0.03, rng=np.random.default_rng(5))  # 53 x 53 cells
    kw = dict(yaws=1, stride=3, method="physics", tile=7)  # 18 x 18 map, 3 x 3 tiles; 6 x 6 states in 4 of them
    local = cost_map(t, talos, workers=1, **kw)
    kw_whole = {k: v for k, v in kw.items() if k != "tile"}
    same_maps(cost_map(t, talos, workers=1, **kw_whole), local)  # the map in one piece, bit for bit
    run = site_map(t, talos, store=tmp_path / "p.zarr", engine="ray", **kw)
    assert int(local.fits.sum()) == 36 and sum(s["states"] > 0 for s in run.tiles) == 4
    assert (run.open().tiles_done == 1).all()
    same_maps(local, run.open().read())
