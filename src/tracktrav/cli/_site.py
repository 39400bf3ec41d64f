"""`tracktrav map` by tiles (`maps.site`): a .zarr site map, or a .npz map solved through a sidecar store."""

from __future__ import annotations

import shutil
import sys

import typer

from ..errors import InputError, MissingExtraError


def _note(text: str) -> None:
    print(text, file=sys.stderr)


def map_tiled(terrain_path, robot_name, output, *, yaws, stride, method, workers, engine, address, tile, restart,
              png, tif, ros_outputs):
    """Solve the map tile by tile into a store; returns (CostMap or None, terrain, robot, cleanup).

    A ``.zarr`` output is the store itself (its overview PNGs are drawn here; the CostMap is None);
    a ``.npz`` output is solved into the sidecar ``OUT.tiles.zarr`` (which makes it resumable), read
    whole, and the sidecar removed by ``cleanup`` once the caller has written the map.
    """
    from ..maps import site_map
    from ..maps.site import check_engine
    from ..maps.store import is_store
    from ..robot import load_robot

    check_engine(engine, address)
    to_store = is_store(output)
    if to_store and ros_outputs:
        raise InputError("--bag and --nav2 need the map in one piece: write a .npz map, or read a window of the "
                         ".zarr site map in Python (SiteMap.read)")
    robot = load_robot(robot_name)
    store = output if to_store else output.with_name(output.stem + ".tiles.zarr")
    try:
        run = site_map(terrain_path, robot, store=store, yaws=yaws, stride=stride, method=method, tile=tile,
                       engine=engine, address=address, workers=workers, restart=restart, progress=True)
    except KeyboardInterrupt:
        if store.exists():
            _note(f"finished tiles are saved in {store}: rerun the same command to resume")
        raise
    plan = run.plan
    rows, cols = plan.grid.shape
    states = sum(t["states"] for t in run.tiles)
    typer.echo(f"{'wrote' if to_store else 'solved'} {store}: {rows} x {cols} cells x {yaws} yaws ({robot.name}, "
               f"{method}, {engine}); {plan.n_tiles} tiles of {plan.tile} cells (halo {plan.halo} DEM cells): "
               f"{run.solved} solved now ({states} states in {run.wall_ms / 1e3:.1f} s), {run.skipped} already done")
    site = run.open()
    if to_store:
        if png:
            try:
                from ..viz.maps import costmap_pngs

                for p in costmap_pngs(site.overview(), output.with_suffix("")):
                    typer.echo(f"wrote {p} (overview)")
            except MissingExtraError as exc:
                _note(f"PNG heat maps skipped: {exc}")
        if tif:
            _note("GeoTIFF bands are written for .npz maps only (a .zarr site map is read by window)")
        return None, None, robot, lambda: None
    from ..terrain import Terrain

    return site.read(), Terrain.load(terrain_path), robot, lambda: shutil.rmtree(store, ignore_errors=True)
