"""Cost map grid, layers, summaries, files and checkpoints (against a stand-in for assess_many)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import reason_at
import _maps_fake
from tracktrav import InputError, MissingExtraError, RobotModel, Terrain
from tracktrav.maps import Checkpoint, CostMap, CostScales, aggregate, combined_cost, cost_map, map_grid, yaw_headings
from tracktrav.options import AssessOptions
from tracktrav.terrain import generators


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture
def fake(monkeypatch):
    calls = []
    _maps_fake.install(monkeypatch, calls=calls)
    return calls


def tilted(size=4.0, res=0.1):
    """A plane rising along +x at 10 deg and along +y at 5 deg (asymmetric, to catch transposed axes)."""
    t = generators.plane(size, res)
    x, y = t.xy_grid()
    return Terrain(np.tan(math.radians(10)) * x + np.tan(math.radians(5)) * y + 0.02 * x * y, res, t.origin)


# ---------------------------------------------------------------- yaws and grid
def test_yaw_headings_are_evenly_spaced_from_zero():
    np.testing.assert_allclose(yaw_headings(4), [0, np.pi / 2, np.pi, 3 * np.pi / 2], atol=1e-15)
    assert yaw_headings(1).tolist() == [0.0]


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "16", None])
def test_yaw_count_must_be_positive_whole_number(bad):
    with pytest.raises(InputError, match=r"^yaws \(number of headings\) must be a whole number >= 1, got "):
        yaw_headings(bad)


def test_cost_map_rejects_zero_yaws(talos):
    with pytest.raises(InputError, match="yaws .* must be a whole number >= 1, got 0"):
        cost_map(tilted(), talos, yaws=0)


def test_grid_geometry_and_fit_margin(talos):
    t = tilted(4.0, 0.1)  # 41 x 41 cells
    opts = AssessOptions()
    g = map_grid(t, talos, 2, opts)
    half = math.ceil((talos.reach + opts.patch_margin) / 0.1)
    assert half == 9
    assert g.shape == (21, 21)
    assert g.resolution == pytest.approx(0.2)
    assert g.origin == (t.origin[0], t.origin[1])
    assert g.rows_fit == (5, 15) and g.cols_fit == (5, 15)  # terrain cells 10..30 at stride 2
    # the fit mask is exactly the cells at least `half` cells from the edge
    xs, ys = g.xs(), g.ys()
    X, Y = np.meshgrid(xs, ys)
    np.testing.assert_array_equal(g.fits, t.contains(X, Y, margin=half * 0.1 + 1e-9))


def test_stride_that_skips_every_fitting_cell_is_refused(talos):
    t = generators.plane(2.2, 0.1)  # 23 cells; the robot fits on terrain cells 9..13
    with pytest.raises(InputError, match=r"^stride 20 skips every cell where robot 'talos' fits \(x in "
                                         r"\[-0\.20, 0\.20\] m, y in \[-0\.20, 0\.20\] m\): use a stride <= 13$"):
        cost_map(t, talos, yaws=4, stride=20)


@pytest.mark.parametrize("bad", [0, -1, 1.5])
def test_stride_must_be_positive_whole_number(talos, bad):
    with pytest.raises(InputError, match=r"^stride must be a whole number >= 1, got "):
        cost_map(tilted(), talos, stride=bad)


def test_terrain_smaller_than_the_robot_is_refused(talos):
    with pytest.raises(InputError, match=r"^terrain of 1\.00 x 1\.00 m has no cell where robot 'talos' fits: "
                                         r"it needs 0\.90 m of terrain on every side"):
        cost_map(generators.plane(1.0, 0.1), talos)


def test_terrain_with_no_valid_cell_is_refused(talos):
    h = np.full((41, 41), np.nan)
    h[:3, :3] = 0.0  # known only in a corner, where the robot does not fit
    with pytest.raises(InputError, match=r"^terrain has no valid cell for robot 'talos': every cell where it "
                                         r"fits has unknown \(NaN\) heights within 0\.14 m of its centre"):
        cost_map(Terrain(h, 0.1, (0, 0)), talos)


def test_bad_method_options_and_checkpoint_are_named(talos):
    with pytest.raises(InputError, match=r"^method must be one of physics, quasistatic, got 'ode'$"):
        cost_map(tilted(), talos, method="ode")
    with pytest.raises(InputError, match=r"^options must be an AssessOptions or a dict of its fields, got int$"):
        cost_map(tilted(), talos, options=3)
    with pytest.raises(InputError, match=r"^unknown option\(s\) frction; known: "):
        cost_map(tilted(), talos, options={"frction": 1})
    with pytest.raises(InputError, match=r"^checkpoint must be a tracktrav.maps.Checkpoint, got str$"):
        cost_map(tilted(), talos, checkpoint="x.npz")
    with pytest.raises(InputError, match=r"^terrain must be a tracktrav Terrain, got ndarray$"):
        cost_map(np.zeros((5, 5)), talos)
    with pytest.raises(InputError, match=r"^cost scale G must be a finite number > 0, got 0.0$"):
        cost_map(tilted(), talos, cost_scales=(0, 1, 1))
    with pytest.raises(InputError, match=r"^workers must be a whole number >= 1, got 0$"):
        cost_map(tilted(), talos, workers=0)


def test_physics_chunks_hold_about_1000_states_per_worker(talos, fake):
    # 41 x 41 terrain, 23 fitting rows x 23 cols x 8 yaws = 184 states a row: 2 workers -> 10 rows a chunk
    cost_map(tilted(4.0, 0.1), talos, yaws=8, method="physics", workers=2)
    assert fake == [10 * 184, 10 * 184, 3 * 184]


# ---------------------------------------------------------------- layers
def test_layers_land_on_the_right_cell_and_yaw(talos, fake):
    t = tilted(4.0, 0.1)
    cm = cost_map(t, talos, yaws=8, stride=2, chunk_rows=3)
    assert cm.shape == (21, 21) and cm.n_yaw == 8 and cm.resolution == pytest.approx(0.2)
    assert set(cm.layers) == {"z", "roll", "pitch", "G", "O", "A", "flipper_front_left", "flipper_front_right",
                              "flipper_rear_left", "flipper_rear_right"}
    X, Y = cm.xy_grid()
    fits = cm.fits
    assert fits.sum() == 11 * 11
    # z is the terrain height at the cell centre: terrain cell (2r, 2c)
    expected_z = t.heights[::2, ::2]
    for k in range(8):
        np.testing.assert_allclose(cm["z"][k][fits], expected_z[fits], atol=1e-12)
        assert np.isnan(cm["z"][k][~fits]).all()
        gx, gy = t.gradient_at(X, Y)
        yaw = cm.yaws[k]
        np.testing.assert_allclose(cm["pitch"][k][fits], -np.arctan(gx * np.cos(yaw) + gy * np.sin(yaw))[fits],
                                   atol=1e-12)
        np.testing.assert_allclose(cm["roll"][k][fits], np.arctan(-gx * np.sin(yaw) + gy * np.cos(yaw))[fits],
                                   atol=1e-12)
        np.testing.assert_allclose(cm["flipper_rear_left"][k][fits], 0.2)
    assert cm.rest[:, fits].all() and not cm.rest[:, ~fits].any()
    assert reason_at(cm, 0, 0, 0) == "the robot does not fit here: too near the terrain edge"
    assert reason_at(cm, 0, 10, 10) == ""
    # chunks of 3 rows over the 11 fitting rows: 4 batches, every fitting state once
    assert sum(fake) == 11 * 11 * 8 and len(fake) == 4


def test_summaries_over_yaw_match_the_layers(talos, fake):
    cm = cost_map(tilted(4.0, 0.1), talos, yaws=8, stride=2)
    fits = cm.fits
    for cost in ("G", "O", "A"):
        np.testing.assert_allclose(cm[f"worst_{cost}"][fits], cm[cost][:, fits].max(axis=0))
        assert np.isnan(cm[f"worst_{cost}"][~fits]).all()
    C = combined_cost(cm["G"], cm["O"], cm["A"])
    best = np.argmin(C, axis=0)
    np.testing.assert_allclose(cm["best_yaw"][fits], cm.yaws[best][fits])
    np.testing.assert_allclose(cm["best_C"][fits], C.min(axis=0)[fits])
    assert cm["valid_fraction"][fits].tolist() == [1.0] * fits.sum()
    assert (cm["valid_fraction"][~fits] == 0).all()


def test_aggregate_by_hand():
    yaws = np.array([0.0, 2.0, 4.0])
    nan = np.nan
    # two cells: the first valid at yaws 0 and 2 (yaw 1 invalid), the second never valid
    A = np.array([[[0.5, nan]], [[nan, nan]], [[1.5, nan]]])
    G = np.array([[[0.05, nan]], [[nan, nan]], [[0.10, nan]]])
    O = np.array([[[0.20, nan]], [[nan, nan]], [[0.01, nan]]])  # noqa: E741
    valid = np.isfinite(A)
    s = aggregate({"G": G, "O": O, "A": A}, valid, yaws, CostScales(G=0.25, O=0.1, A=1.0))
    # C = max(G/0.25, O/0.1, A): yaw 0 -> max(0.2, 2.0, 0.5) = 2.0; yaw 2 -> max(0.4, 0.1, 1.5) = 1.5
    assert s["worst_A"][0, 0] == 1.5 and s["worst_G"][0, 0] == 0.10 and s["worst_O"][0, 0] == 0.20
    assert s["worst_C"][0, 0] == pytest.approx(2.0)
    assert s["best_C"][0, 0] == pytest.approx(1.5) and s["best_yaw"][0, 0] == 4.0
    assert s["valid_fraction"][0, 0] == pytest.approx(2 / 3)
    assert s["unstable_fraction"][0, 0] == pytest.approx(1 / 3)
    for name in ("worst_A", "worst_C", "best_C", "best_yaw"):
        assert np.isnan(s[name][0, 1])
    assert s["valid_fraction"][0, 1] == 0 and s["unstable_fraction"][0, 1] == 0


def test_map_over_holes_completes_with_the_holes_neighbourhood_invalid(talos, fake):
    t = generators.plane(5.0, 0.1)
    h = t.heights.copy()
    h[24:27, 24:27] = np.nan  # a 0.3 m hole at the centre
    cm = cost_map(Terrain(h, 0.1, t.origin), talos, yaws=4)
    X, Y = cm.xy_grid()
    d = np.hypot(X, Y)
    fits = cm.fits
    near = fits & (d < 0.3)
    far = fits & (d > talos.reach + 0.35)  # the hole, its bilinear reach and the robot
    assert near.any() and far.any()
    assert not cm.rest[:, near].any()
    assert cm.rest[:, far].all()
    k, r, c = 0, 25, 25
    assert reason_at(cm, k, r, c) == _maps_fake.REASON_NAN
    assert np.isnan(cm["A"][:, near]).all() and np.isnan(cm["worst_A"][near]).all()


def test_index_finds_the_nearest_cell_and_yaw(talos, fake):
    cm = cost_map(tilted(4.0, 0.1), talos, yaws=8, stride=2)
    k, r, c = cm.index(0.21, -0.39, math.radians(44))
    X, Y = cm.xy_grid()
    assert (k, X[r, c], Y[r, c]) == (1, pytest.approx(0.2), pytest.approx(-0.4))
    assert cm.index(100.0, 0.0, 0.0) == (-1, -1, -1)
    assert cm.index(0.0, 0.0, -math.radians(45))[0] == 7


def test_unknown_layer_name_is_named(talos, fake):
    cm = cost_map(tilted(), talos, yaws=2, stride=4)
    with pytest.raises(InputError, match=r"^cost map has no layer 'H'; known: z, roll, pitch, G, O, A, "):
        cm["H"]


# ---------------------------------------------------------------- files
def _assert_same(a: CostMap, b: CostMap):
    assert a.shape == b.shape and a.n_yaw == b.n_yaw and a.stride == b.stride
    np.testing.assert_array_equal(a.yaws, b.yaws)
    np.testing.assert_array_equal(a.origin, b.origin)
    assert a.resolution == b.resolution and a.method == b.method and a.robot == b.robot
    assert a.flipper_names == b.flipper_names and a.reasons == b.reasons
    for name in a.layers:
        np.testing.assert_array_equal(a[name], b[name])
    for name in a.summary:
        np.testing.assert_array_equal(a[name], b[name])
    np.testing.assert_array_equal(a.rest, b.rest)
    np.testing.assert_array_equal(a.reason_code, b.reason_code)
    np.testing.assert_array_equal(a.fits, b.fits)
    assert a.cost_scales == b.cost_scales


def test_npz_round_trip(talos, fake, tmp_path):
    cm = cost_map(tilted(), talos, yaws=4, stride=2, cost_scales=(0.3, 0.2, 1.0))
    cm.save(tmp_path / "m.npz")
    _assert_same(cm, CostMap.load(tmp_path / "m.npz"))
    with np.load(tmp_path / "m.npz", allow_pickle=False) as data:  # readable without tracktrav, no pickle
        assert data["G"].shape == (4, 21, 21) and data["worst_A"].shape == (21, 21)


def test_load_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match=r"^cost map file .*nope\.npz does not exist$"):
        CostMap.load(tmp_path / "nope.npz")
    generators.plane(2.0, 0.1).save(tmp_path / "dem.npz")
    with pytest.raises(InputError, match=r"dem\.npz is not a tracktrav cost map \(expected key format = "):
        CostMap.load(tmp_path / "dem.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match=r"junk\.npz is not a readable cost map \.npz"):
        CostMap.load(tmp_path / "junk.npz")
    (tmp_path / "m.csv").write_text("")
    with pytest.raises(InputError, match=r"m\.csv: unsupported cost map format \.csv; expected one of \.npz \.zarr$"):
        CostMap.load(tmp_path / "m.csv")


def test_save_rejects_unknown_suffix(talos, fake, tmp_path):
    cm = cost_map(tilted(), talos, yaws=2, stride=4)
    with pytest.raises(InputError, match=r"^cannot write a cost map to .*m\.png: unsupported format \.png; "
                                         r"expected one of \.npz \.tif \.tiff \(a \.zarr site map is written tile by tile"):
        cm.save(tmp_path / "m.png")


def test_geotiff_bands(talos, fake, tmp_path):
    rasterio = pytest.importorskip("rasterio")
    cm = cost_map(tilted(), talos, yaws=4, stride=2)
    cm.save(tmp_path / "m.tif")
    with rasterio.open(tmp_path / "m.tif") as src:
        names = list(src.descriptions)
        assert names[:8] == list(cm.summary)
        assert "G@yaw=90deg" in names and "flipper_front_left@yaw=270deg" in names
        assert src.count == len(cm.summary) + (len(cm.layer_names) + 1) * 4
        z90 = src.read(names.index("z@yaw=90deg") + 1)
        np.testing.assert_allclose(z90[::-1], cm["z"][1].astype(np.float32), equal_nan=True)
        # the centre of pixel (row 0, col 0) is the map's north-west cell centre
        rows, cols = cm.shape
        x, y = src.xy(0, 0)
        assert (x, y) == (pytest.approx(cm.origin[0]), pytest.approx(cm.origin[1] + (rows - 1) * cm.resolution))


def test_geotiff_without_rasterio_names_the_extra(talos, fake, tmp_path, monkeypatch):
    from tracktrav.maps import io as maps_io

    def missing(module, extra):
        raise MissingExtraError(module, extra)

    monkeypatch.setattr(maps_io, "require", missing)
    cm = cost_map(tilted(), talos, yaws=2, stride=4)
    with pytest.raises(MissingExtraError, match=r"pip install 'tracktrav\[io\]'"):
        cm.save(tmp_path / "m.tif")


# ---------------------------------------------------------------- checkpoints
def test_interrupted_map_resumes_without_recomputing(talos, monkeypatch, tmp_path):
    t = tilted(4.0, 0.1)
    ck = Checkpoint.beside(tmp_path / "m.npz")
    assert ck.path.name == "m.checkpoint.npz"
    _maps_fake.install(monkeypatch, fail_after=2)
    with pytest.raises(KeyboardInterrupt):
        cost_map(t, talos, yaws=4, stride=2, method="physics", checkpoint=ck, chunk_rows=3)
    assert ck.exists()
    calls = []
    _maps_fake.install(monkeypatch, calls=calls)
    resumed = cost_map(t, talos, yaws=4, stride=2, method="physics", checkpoint=ck, chunk_rows=3)
    # 11 fitting rows in chunks of 3: two chunks (6 rows) were saved, two (3 + 2 rows) remain
    assert calls == [3 * 11 * 4, 2 * 11 * 4]
    fresh = cost_map(t, talos, yaws=4, stride=2, method="physics", chunk_rows=3)
    _assert_same(resumed, fresh)
    # a finished run leaves everything done: nothing is recomputed
    calls.clear()
    cost_map(t, talos, yaws=4, stride=2, method="physics", checkpoint=ck, chunk_rows=3)
    assert calls == []
    ck.remove()
    assert not ck.exists()


def test_checkpoint_from_other_inputs_is_refused_naming_the_mismatch(talos, fake, tmp_path):
    t = tilted(4.0, 0.1)
    ck = Checkpoint(tmp_path / "m.checkpoint.npz")
    cost_map(t, talos, yaws=4, stride=2, method="physics", checkpoint=ck)
    with pytest.raises(InputError, match=r"^checkpoint .*m\.checkpoint\.npz was made with different inputs "
                                         r"\(yaws 4 there, 8 now\): rerun with the same inputs to resume, or "
                                         r"delete it to start over$"):
        cost_map(t, talos, yaws=8, stride=2, method="physics", checkpoint=ck)
    with pytest.raises(InputError, match=r"different inputs \(robot talos \(\w+\) there, scout \(\w+\) now\)"):
        cost_map(t, RobotModel.load("scout"), yaws=4, stride=2, method="physics", checkpoint=ck)
    other = Terrain(t.heights + 0.01, t.resolution, t.origin)
    with pytest.raises(InputError, match=r"different inputs \(terrain 41 x 41 cells at 0\.1 m \(\w+\) there, "
                                         r"41 x 41 cells at 0\.1 m \(\w+\) now\)"):
        cost_map(other, talos, yaws=4, stride=2, method="physics", checkpoint=ck)
    with pytest.raises(InputError, match=r"\(stride 2 there, 1 now; method physics there, quasistatic now\)"):
        cost_map(t, talos, yaws=4, stride=1, method="quasistatic", checkpoint=ck)
    with pytest.raises(InputError, match=r"\(options \w+ there, \w+ now\)"):
        cost_map(t, talos, yaws=4, stride=2, method="physics", checkpoint=ck, options=AssessOptions(friction=1.0))


def test_unreadable_checkpoint_is_named(talos, fake, tmp_path):
    ck = Checkpoint(tmp_path / "m.checkpoint.npz")
    ck.path.write_bytes(b"garbage")
    with pytest.raises(InputError, match=r"^checkpoint .*m\.checkpoint\.npz is unreadable .*delete it to start over$"):
        cost_map(tilted(), talos, yaws=2, stride=4, checkpoint=ck)


def test_one_table_of_cost_map_formats_by_suffix():
    from tracktrav.maps.io import COSTMAP_FORMATS, SITE_MAP, map_output_format
    from tracktrav.maps.store import is_store

    assert [f.suffixes for f in COSTMAP_FORMATS] == [(".npz",), (".tif", ".tiff"), (".zarr",)]
    assert map_output_format("m.NPZ").name == "cost map NPZ" and map_output_format("m.zarr") is SITE_MAP
    assert is_store("a/m.zarr") and not is_store("m.npz")
    with pytest.raises(InputError, match=r"^output m\.tif: unsupported cost map format \.tif; expected one of "
                                         r"\.npz \.zarr \(OUT\.tif and the PNGs are written beside a \.npz\)$"):
        map_output_format("m.tif")
    with pytest.raises(InputError, match=r"^cannot write the learnt map to m\.zarr: unsupported format \.zarr; "
                                         r"expected one of \.npz$"):
        map_output_format("m.zarr", "the learnt map", whole=True)


def test_the_old_name_valid_warns_and_stands_for_rest():
    """`CostMap.valid` and `ArcFan.valid` (at rest) are deprecated aliases of ``rest`` for one release."""
    from tracktrav.maps import ArcFan

    rest = np.ones((1, 2, 2), bool)
    layers = {n: np.zeros((1, 2, 2)) for n in ("z", "roll", "pitch", "G", "O", "A")}
    common = dict(yaws=[0.0], resolution=0.1, origin=(0, 0), stride=1, method="quasistatic", robot="r",
                  flipper_names=(), layers=layers, reason_code=np.zeros((1, 2, 2), np.int16), reasons=("",),
                  fits=np.ones((2, 2), bool))
    with pytest.warns(DeprecationWarning, match="use rest="):
        old = CostMap(valid=rest, **common)
    with pytest.warns(DeprecationWarning, match="CostMap.rest"):
        assert old.valid is old.rest
    assert CostMap(rest=rest, **common)["valid"] is not None  # the file's layer name is unchanged
    assert isinstance(ArcFan.valid, property) and "rest" in ArcFan.valid.__doc__
