"""`tracktrav terrain import` and `tracktrav terrain show`: outputs, and one-line errors with exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tracktrav.cli import main
from tracktrav.terrain import Terrain
from tracktrav.terrain.io import load_dem_layers, save_points, save_terrain

pytest.importorskip("trimesh")
pytest.importorskip("matplotlib")


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def plane_cloud(tmp_path):
    rng = np.random.default_rng(4)
    xy = rng.uniform(-1, 1, size=(4000, 2))
    pts = np.column_stack([xy, 0.1 * xy[:, 0] + 0.5])
    path = tmp_path / "plane.pcd"
    save_points(path, pts)
    return path


def test_import_cloud_with_transform_and_show(tmp_path, capsys, plane_cloud):
    out_npz = tmp_path / "dem.npz"
    code, out, err = run(capsys, "terrain", "import", plane_cloud, "-o", out_npz, "-r", "0.1", "--statistic", "mean",
                         "--transform", "1,0,0,0, 0,1,0,0, 0,0,1,-0.5", "--max-hole", "0.2")
    assert code == 0, err
    assert "wrote" in out and "21 x 21 cells at 0.1 m" in out
    layers = load_dem_layers(out_npz)
    x, _ = layers.terrain.xy_grid()
    known = np.isfinite(layers.terrain.heights)
    assert known.mean() > 0.98  # corner cells cover a quarter of a cell of the cloud's extent
    np.testing.assert_allclose(layers.terrain.heights[known], 0.1 * x[known], atol=0.011)  # mean of a plane in a cell
    assert layers.counts.sum() == 4000
    code, out, err = run(capsys, "terrain", "show", out_npz)
    assert code == 0, err
    assert "21 x 21 cells" in out and "resolution  0.1 m" in out and "unknown" in out
    assert "local slope" in out and "roughness" in out
    assert (tmp_path / "dem.png").stat().st_size > 1000
    code, out, err = run(capsys, "terrain", "show", out_npz, "--json", "--no-png", "--window", "0.5")
    info = json.loads(out)
    assert info["slope_deg"] == pytest.approx(np.degrees(np.arctan(0.1)), abs=0.3)
    assert info["local_slope_deg"]["median"] == pytest.approx(np.degrees(np.arctan(0.1)), abs=0.5)
    assert info["local_roughness"]["median"] < 0.01
    assert "png" not in info


def test_show_statistics_on_a_known_plane(tmp_path, capsys):
    x, y = np.meshgrid(np.arange(41) * 0.05, np.arange(31) * 0.05)
    save_terrain(Terrain(np.tan(np.radians(20)) * y, 0.05, (0, 0)), tmp_path / "p.npz")
    code, out, err = run(capsys, "terrain", "show", tmp_path / "p.npz", "--json", "-o", tmp_path / "relief.png")
    info = json.loads(out)
    assert (info["rows"], info["cols"], info["resolution"]) == (31, 41, 0.05)
    assert info["slope_deg"] == pytest.approx(20.0, abs=1e-9)
    assert info["local_slope_deg"]["max"] == pytest.approx(20.0, abs=1e-9)
    assert info["local_roughness"]["max"] == pytest.approx(0.0, abs=1e-6)
    assert info["unknown_fraction"] == 0 and info["height_min"] == 0
    assert (tmp_path / "relief.png").exists()


def test_import_mesh_tiled_to_geotiff(tmp_path, capsys, data_file):
    out_tif = tmp_path / "stepfield3x3.tif"
    code, out, err = run(capsys, "terrain", "import", data_file("nist/stepfield.dae"), "-o", out_tif,
                         "-r", "0.02", "--tile", "3x3", "--png", tmp_path / "sf.png")
    assert code == 0, err
    assert "150 x 150 cells" in out and (tmp_path / "sf.png").exists()
    layers = load_dem_layers(out_tif)
    assert layers.terrain.shape == (150, 150)
    np.testing.assert_allclose(np.nanmax(layers.terrain.heights), 0.4, atol=1e-6)


def test_import_lidar_scan_with_calibration(tmp_path, capsys, data_file):
    out_npz = tmp_path / "marv.npz"
    code, out, err = run(capsys, "terrain", "import", data_file("monoforce/marv_lidar_scan.npz"), "-o", out_npz,
                         "-r", "0.1", "--transform", data_file("monoforce/marv_calibration.yaml"),
                         "--key", "T_base_link__os_sensor", "--crop=-4,4,-4,4", "--min-range", "0.7",
                         "--statistic", "min")
    assert code == 0, err
    layers = load_dem_layers(out_npz)
    assert layers.terrain.shape == (81, 81)
    x, y = layers.terrain.xy_grid()
    r = np.hypot(x, y)
    assert -0.15 < np.nanmedian(layers.terrain.heights[(r > 0.8) & (r < 1.5)]) < 0.0  # ground ~0.07 m below base
    assert np.isnan(layers.terrain.heights[r < 0.5]).all()  # the blind zone under the robot


def test_import_with_poses(tmp_path, capsys, plane_cloud):
    rows = [",".join(map(str, [t, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, dz])) for t, dz in ((1.0, 0.0), (2.0, -0.5))]
    (tmp_path / "poses.csv").write_text("\n".join(rows) + "\n")
    code, out, err = run(capsys, "terrain", "import", plane_cloud, "-o", tmp_path / "d.npz", "-r", "0.2",
                         "--poses", tmp_path / "poses.csv", "--stamp", "1.9", "--statistic", "mean")
    assert code == 0, err
    h = load_dem_layers(tmp_path / "d.npz").terrain.heights
    assert abs(np.nanmean(h)) < 0.02


def test_import_png_heightmap(tmp_path, capsys, data_file):
    code, out, err = run(capsys, "terrain", "import", data_file("gridmap/terrain.png"), "-o", tmp_path / "t.npz",
                         "-r", "0.02", "--height-range", "0,1")
    assert code == 0, err
    assert load_dem_layers(tmp_path / "t.npz").terrain.shape == (500, 500)


def test_import_svm_method(tmp_path, capsys):
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(0, 1, 800), rng.uniform(0, 1, 800), rng.normal(0, 0.005, 800)])
    save_points(tmp_path / "c.xyz", pts)
    code, out, err = run(capsys, "terrain", "import", tmp_path / "c.xyz", "-o", tmp_path / "s.npz", "-r", "0.1",
                         "--method", "svm", "--svm-sigma", "0.25", "--svm-max-points", "500")
    assert code == 0, err
    h = load_dem_layers(tmp_path / "s.npz").terrain.heights
    assert np.nanmax(np.abs(h)) < 0.02


@pytest.fixture
def calib(tmp_path):
    path = tmp_path / "cal.yaml"
    path.write_text("T_a:\n  rows: 4\n  cols: 4\n  data: [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]\n")
    return path


@pytest.mark.parametrize("args,message", [
    (["{tmp}/missing.pcd", "-o", "{tmp}/o.npz"], "terrain source {tmp}/missing.pcd does not exist"),
    (["{tmp}/c.foo", "-o", "{tmp}/o.npz"], "unsupported format .foo"),
    (["{tmp}/bad.pcd", "-o", "{tmp}/o.npz"], "malformed PCD header"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--transform", "2,0,0,0,0,1,0,0,0,0,1,0"], "is not rigid"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--transform", "1,2,3"], "12 (3x4) or 16 (4x4) numbers"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--transform", "{tmp}/cal.yaml", "--key", "T_b"],
     "has no key 'T_b'; available keys: T_a"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--poses", "{tmp}/poses.csv", "--stamp", "9"], "lies outside the poses"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--poses", "{tmp}/poses.csv"], "--poses needs --stamp"),
    (["{cloud}", "-o", "{tmp}/o.npz", "-r", "0"], "--resolution must be > 0 m, got 0"),
    (["{cloud}", "-o", "{tmp}/o.npz", "-r", "-0.1"], "--resolution must be > 0 m"),
    (["{cloud}", "-o", "{tmp}/o.txt"], "cannot write --output to"),
    (["{cloud}", "-o", "{tmp}/o.png"], "unsupported format .png; expected one of .npz .tif .tiff"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--statistic", "mode"], "statistic must be one of"),
    # the options before the data: a bad option on a cloud too small for a DEM names the option
    (["{tmp}/two.xyz", "-o", "{tmp}/o.npz", "--statistic", "bogus"], "statistic must be one of"),
    (["{tmp}/two.xyz", "-o", "{tmp}/o.npz", "--min-points", "0"], "min_points must be >= 1"),
    (["{tmp}/garbage.las", "-o", "{tmp}/o.npz"], "garbage.las: not a LAS/LAZ file"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--crop", "1,2,3"], "--crop needs 4 or 6 comma-separated numbers"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--crop=5,6,5,6"], "no point lies inside the crop box"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--method", "poisson"], "method must be one of bin, svm"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--tile", "3by3"], "--tile must look like 3x3"),
    (["{cloud}", "-o", "{tmp}/o.npz", "--key", "T_a"], "--key names a matrix in a --transform file"),
    (["{tmp}/nan.xyz", "-o", "{tmp}/o.npz"], "no valid points"),
    (["{tmp}/down.obj", "-o", "{tmp}/o.npz"], "no upward-facing faces"),
    (["{tmp}/down.obj", "-o", "{tmp}/o.npz", "--crop=0,1,0,1"], "--crop apply to point clouds"),
])
def test_import_errors_are_one_line_with_exit_2(tmp_path, capsys, plane_cloud, calib, args, message):
    (tmp_path / "c.foo").write_text("1 2 3\n")
    (tmp_path / "bad.pcd").write_text("VERSION 0.7\nFIELDS x y z\nBOGUS 1\n")
    (tmp_path / "nan.xyz").write_text("nan nan nan\n0 0 0\n")
    (tmp_path / "two.xyz").write_text("0 0 0\n1 1 1\n")
    (tmp_path / "garbage.las").write_bytes(np.random.default_rng(1).bytes(2000))
    (tmp_path / "down.obj").write_text("v 0 0 0\nv 0 1 0\nv 1 0 0\nf 1 2 3\n")  # normal -z
    (tmp_path / "poses.csv").write_text("1,1,0,0,0,0,1,0,0,0,0,1,0\n2,1,0,0,0,0,1,0,0,0,0,1,0\n")
    fill = {"tmp": tmp_path, "cloud": plane_cloud}
    code, out, err = run(capsys, "terrain", "import", *[a.format(**fill) for a in args])
    assert code == 2
    assert err.startswith("tracktrav: error: ") and err.count("\n") == 1, err
    assert message.format(**fill) in err
    assert not (tmp_path / "o.npz").exists()


@pytest.mark.parametrize("setup,args,message", [
    (None, ["{tmp}/none.npz"], "terrain file {tmp}/none.npz does not exist"),
    ("x.npz", ["{tmp}/x.npz"], "not a readable .npz DEM"),
    ("ok.npz", ["{tmp}/ok.npz", "--window", "0"], "--window must be > 0 m"),
    ("g.png", ["{tmp}/g.png", "--no-png"], "give the height range"),
    ("g.png", ["{tmp}/g.png", "--no-png", "--height-range", "0,1", "--resolution", "0"], "--resolution must be > 0 m"),
    ("x.asc", ["{tmp}/x.asc"], "unsupported DEM format .asc"),
])
def test_show_errors(tmp_path, capsys, setup, args, message):
    if setup == "x.npz":
        (tmp_path / setup).write_bytes(b"not a zip")
    elif setup == "ok.npz":
        save_terrain(Terrain(np.zeros((3, 3)), 0.1, (0, 0)), tmp_path / setup)
    elif setup == "g.png":
        from PIL import Image

        Image.fromarray(np.zeros((4, 4), dtype=np.uint8)).save(tmp_path / setup)
    elif setup:
        (tmp_path / setup).write_text("1")
    code, out, err = run(capsys, "terrain", "show", *[a.format(tmp=tmp_path) for a in args])
    assert code == 2
    assert err.count("\n") == 1 and message.format(tmp=tmp_path) in err, err
