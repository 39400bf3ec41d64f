"""Raster DEMs: NPZ with layers, GeoTIFF and PNG heightmaps round-trip; bad rasters are rejected."""

from __future__ import annotations

import numpy as np
import pytest

from tracktrav.errors import InputError
from tracktrav.terrain import Terrain
from tracktrav.terrain.io import load_dem_layers, load_terrain, save_terrain
from tracktrav.terrain.io.image import read_heightmap

rasterio = pytest.importorskip("rasterio")
Image = pytest.importorskip("PIL.Image")


@pytest.fixture
def dem():
    rng = np.random.default_rng(1)
    h = rng.normal(0.0, 0.1, size=(7, 11))  # not square: rows (y) != cols (x)
    h[2, 3] = np.nan
    return Terrain(h, 0.25, (-1.5, 2.0))


def assert_same(a: Terrain, b: Terrain, atol=0.0):
    assert a.shape == b.shape
    assert a.resolution == pytest.approx(b.resolution, abs=1e-12)
    np.testing.assert_allclose(a.origin, b.origin, atol=1e-9)
    np.testing.assert_array_equal(np.isnan(a.heights), np.isnan(b.heights))
    np.testing.assert_allclose(a.heights, b.heights, atol=atol, equal_nan=True)


@pytest.mark.parametrize("suffix", [".npz", ".tif"])
def test_dem_round_trip_with_layers(tmp_path, dem, suffix):
    counts = np.arange(77).reshape(7, 11) % 4
    filled = counts == 3
    save_terrain(dem, tmp_path / f"d{suffix}", layers={"counts": counts, "filled": filled})
    back = load_dem_layers(tmp_path / f"d{suffix}")
    assert_same(back.terrain, dem)
    np.testing.assert_array_equal(back.counts, counts)
    np.testing.assert_array_equal(back.filled, filled)
    assert_same(load_terrain(tmp_path / f"d{suffix}"), dem)


def test_geotiff_geotransform_and_north_up_rows(tmp_path, dem):
    save_terrain(dem, tmp_path / "d.tif")
    with rasterio.open(tmp_path / "d.tif") as ds:
        t = ds.transform
        assert (t.a, t.e) == (0.25, -0.25)
        assert t.c == pytest.approx(-1.5 - 0.125) and t.f == pytest.approx(2.0 + 6 * 0.25 + 0.125)
        np.testing.assert_array_equal(ds.read(1)[0], dem.heights[-1])  # raster row 0 = the north edge


def _write_tif(path, data, transform, nodata=None):
    with rasterio.open(path, "w", driver="GTiff", height=data.shape[0], width=data.shape[1], count=1,
                       dtype="float32", transform=transform, nodata=nodata) as ds:
        ds.write(data.astype("float32"), 1)


def test_geotiff_nodata_becomes_nan(tmp_path):
    from affine import Affine

    data = np.array([[1.0, -9999.0], [3.0, 4.0]])
    _write_tif(tmp_path / "n.tif", data, Affine(0.5, 0.0, 10.0, 0.0, -0.5, 20.0), nodata=-9999.0)
    t = load_terrain(tmp_path / "n.tif")
    np.testing.assert_array_equal(t.heights, [[3, 4], [1, np.nan]])
    np.testing.assert_allclose(t.origin, [10.25, 19.25])


def test_rotated_geotiff_is_rejected(tmp_path):
    from affine import Affine

    _write_tif(tmp_path / "r.tif", np.ones((3, 3)), Affine(0.5, 0.1, 0.0, 0.1, -0.5, 0.0))
    with pytest.raises(InputError, match="geotransform is rotated or sheared"):
        load_terrain(tmp_path / "r.tif")
    _write_tif(tmp_path / "s.tif", np.ones((3, 3)), Affine(0.5, 0.0, 0.0, 0.0, -0.25, 0.0))
    with pytest.raises(InputError, match="pixels are not square"):
        load_terrain(tmp_path / "s.tif")


@pytest.mark.parametrize("name,content,message", [
    ("e.tif", b"", "empty file"),
    ("t.tif", b"II*\x00garbage", "not a readable GeoTIFF"),
    ("e.png", b"", "empty file"),
    ("t.png", b"\x89PNG\r\n\x1a\nbroken", "not a readable image"),
    ("t.npz", b"PK\x03\x04broken", "not a readable .npz DEM"),
])
def test_empty_and_truncated_rasters(tmp_path, name, content, message):
    (tmp_path / name).write_bytes(content)
    with pytest.raises(InputError, match=message):
        load_terrain(tmp_path / name, resolution=0.1, height_range=(0, 1)) if name.endswith(".png") else \
            load_terrain(tmp_path / name)


def test_png_heightmap_round_trip(tmp_path, dem):
    save_terrain(dem, tmp_path / "h.png")
    back = load_terrain(tmp_path / "h.png")
    span = np.nanmax(dem.heights) - np.nanmin(dem.heights)
    assert_same(back, dem, atol=span / 65534 / 2 * 1.01)


def test_png_heightmap_with_given_range(tmp_path):
    img = np.array([[0, 255], [51, 102]], dtype=np.uint8)  # row 0 = top of the picture = +y
    Image.fromarray(img).save(tmp_path / "g.png")
    t = read_heightmap(tmp_path / "g.png", height_range=(-1.0, 1.0), resolution=0.5)
    np.testing.assert_allclose(t.heights, [[-1 + 0.4, -1 + 0.8], [-1.0, 1.0]])
    np.testing.assert_allclose(t.origin, [-0.25, -0.25])
    Image.fromarray(np.array([[0, 65535], [0, 0]], dtype=np.uint16)).save(tmp_path / "g16.png")
    t16 = read_heightmap(tmp_path / "g16.png", height_range=(0.0, 2.0), resolution=0.1)
    assert t16.heights[1, 1] == pytest.approx(2.0)
    with pytest.raises(InputError, match="give the height range"):
        read_heightmap(tmp_path / "g.png", resolution=0.5)
    with pytest.raises(InputError, match="give the resolution"):
        read_heightmap(tmp_path / "g.png", height_range=(0, 1))
    with pytest.raises(InputError, match="heightmap resolution must be > 0"):
        read_heightmap(tmp_path / "g.png", height_range=(0, 1), resolution=0.0)
    with pytest.raises(InputError, match="z_max >= z_min"):
        read_heightmap(tmp_path / "g.png", height_range=(1, 0), resolution=0.1)
    colour = np.zeros((2, 2, 3), dtype=np.uint8)
    colour[0, 0] = (255, 0, 0)
    Image.fromarray(colour).save(tmp_path / "rgb.png")
    with pytest.raises(InputError, match="must be a greyscale image, got a colour RGB image"):
        read_heightmap(tmp_path / "rgb.png", height_range=(0, 1), resolution=0.1)


def test_grid_map_terrain_png(data_file):
    png = data_file("gridmap/terrain.png")
    t = read_heightmap(png, height_range=(0.0, 1.0), resolution=0.02)
    assert t.shape == (500, 500)
    with Image.open(png) as img:  # grey stored as RGBA
        transparent = np.asarray(img.getchannel("A"))[::-1] < 128
    np.testing.assert_array_equal(np.isnan(t.heights), transparent)
    assert t.size == pytest.approx((9.98, 9.98))
    assert 0.0 <= np.nanmin(t.heights) and np.nanmax(t.heights) <= 1.0
    with Image.open(png) as img:
        top_left = np.asarray(img.convert("RGB"), dtype=float)[0, 0].mean() / 255.0
    assert t.heights[-1, 0] == pytest.approx(top_left)  # image top-left = (x_min, y_max)


def test_unknown_dem_suffixes(tmp_path, dem):
    with pytest.raises(InputError, match="unsupported format .asc"):
        save_terrain(dem, tmp_path / "d.asc")
    (tmp_path / "d.asc").write_text("x")
    with pytest.raises(InputError, match="unsupported format .asc"):
        load_terrain(tmp_path / "d.asc")
