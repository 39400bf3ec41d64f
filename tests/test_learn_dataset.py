"""The chunked dataset folder: manifest, refusal of other settings, resume, determinism, formats."""

import json
import math

import numpy as np
import pytest

from _synthetic import synthetic_assess
from tracktrav import InputError, RobotModel
from tracktrav.learn.dataset import MANIFEST, open_dataset, read_dataset, robot_hash
from tracktrav.learn.run import generate
from tracktrav.learn.samples import SampleTask, column_names
from tracktrav.learn.patches import FeatureRanges, sample_specs

TIMING = [f"t_{s}" for s in ("stabilize", "articulate", "G", "O", "A", "total")]


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def scout():
    return RobotModel.load("scout")


def run(robot, path, n, **kw):
    kw.setdefault("evaluator", synthetic_assess)
    kw.setdefault("workers", 1)
    kw.setdefault("chunk_size", 8)
    return generate(robot, path, n, **kw)


def assert_same_rows(a, b, skip=TIMING):
    assert set(a) == set(b)
    for k in a:
        if k in skip:
            continue
        if a[k].dtype == object:
            assert list(a[k]) == list(b[k]), k
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_robot_hash_ignores_the_source_but_not_the_geometry(talos, scout):
    from dataclasses import replace

    assert robot_hash(talos) == robot_hash(replace(talos, source="elsewhere.yaml", description="x"))
    assert robot_hash(talos) != robot_hash(scout)
    assert robot_hash(talos) != robot_hash(replace(talos, chassis=replace(talos.chassis, mass=talos.chassis.mass + 1)))


def test_rows_hold_features_state_costs_and_timings(talos, tmp_path):
    folder, stats = run(talos, tmp_path / "d", 20)
    assert (stats.requested, stats.existing, stats.written) == (20, 0, 20)
    manifest, rows = read_dataset(tmp_path / "d")
    assert list(rows) == column_names(talos)
    np.testing.assert_array_equal(rows["index"], np.arange(20))
    assert rows["valid"].all() and rows["converged"].all()
    assert {"flipper_front_left", "flipper_rear_right", "bogie_0", "bogie_1", "G", "O", "A", "dyaw"} <= set(rows)
    # realised features are measured, not copied from the request
    assert not np.array_equal(rows["slope"], rows["slope_target"])
    assert np.abs(rows["slope"] - rows["slope_target"]).max() < math.radians(10)
    data = json.loads((tmp_path / "d" / MANIFEST).read_text())
    assert data["robot"] == {"name": "talos", "hash": robot_hash(talos)}
    assert data["seed"] == 0 and data["method"] == "physics" and data["sampler"] == "sobol"
    assert data["ranges"]["slope_deg"] == [0.0, pytest.approx(25.0)]


def test_same_seed_same_dataset_and_extension_keeps_the_prefix(talos, tmp_path):
    run(talos, tmp_path / "a", 24)
    run(talos, tmp_path / "b", 10, chunk_size=3)
    run(talos, tmp_path / "b", 24, chunk_size=5)  # extend: only 14 new samples
    _, a = read_dataset(tmp_path / "a")
    _, b = read_dataset(tmp_path / "b")
    assert_same_rows(a, b)
    run(talos, tmp_path / "c", 24, seed=1)
    _, c = read_dataset(tmp_path / "c")
    assert not np.array_equal(a["slope"], c["slope"])


def test_resume_after_an_interruption_loses_only_the_chunk_in_flight(talos, tmp_path):
    calls = []

    def stop_after_two_chunks(done, total):
        calls.append(done)
        if len(calls) == 3:  # the initial call, then two written chunks
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run(talos, tmp_path / "d", 40, progress=stop_after_two_chunks)
    folder = open_dataset(tmp_path / "d", read_dataset(tmp_path / "d")[0])
    np.testing.assert_array_equal(folder.done(), np.arange(16))
    # a half-written chunk of a killed process is a hidden temporary file: ignored, then removed
    (tmp_path / "d" / "data" / ".chunk-00000016.parquet.tmp").write_bytes(b"garbage")
    _, stats = run(talos, tmp_path / "d", 40)
    assert (stats.existing, stats.written) == (16, 24)
    assert not list((tmp_path / "d" / "data").glob(".*.tmp"))
    _, rows = read_dataset(tmp_path / "d")
    np.testing.assert_array_equal(rows["index"], np.arange(40))
    run(talos, tmp_path / "ref", 40)
    assert_same_rows(rows, read_dataset(tmp_path / "ref")[1])
    # a rerun of a complete dataset evaluates nothing
    assert run(talos, tmp_path / "d", 40)[1].written == 0


def test_a_lost_chunk_is_recomputed_without_duplicates(talos, tmp_path):
    run(talos, tmp_path / "d", 24)
    files = sorted((tmp_path / "d" / "data").iterdir())
    files[1].unlink()
    _, stats = run(talos, tmp_path / "d", 24, chunk_size=5)
    assert stats.written == 8
    _, rows = read_dataset(tmp_path / "d")
    np.testing.assert_array_equal(rows["index"], np.arange(24))


@pytest.mark.parametrize("change, message", [
    ({"robot": "scout"}, "differs in robot (talos model "),
    ({"seed": 2}, "differs in seed (0 vs 2)"),
    ({"method": "quasistatic"}, "differs in method (physics vs quasistatic)"),
    ({"sampler": "halton"}, "differs in sampler (sobol vs halton)"),
    ({"format": "csv"}, "differs in format (parquet vs csv)"),
    ({"ranges": FeatureRanges(roughness=(0.0, 0.1))}, "differs in ranges"),
])
def test_another_robot_seed_or_method_is_refused_and_nothing_is_lost(talos, scout, tmp_path, change, message):
    run(talos, tmp_path / "d", 16)
    before = {p.name: p.read_bytes() for p in (tmp_path / "d").rglob("*") if p.is_file()}
    kw = dict(change)
    robot = scout if kw.pop("robot", None) == "scout" else talos
    with pytest.raises(InputError) as err:
        run(robot, tmp_path / "d", 32, **kw)
    text = str(err.value)
    assert message in text and "use another folder" in text and "\n" not in text
    after = {p.name: p.read_bytes() for p in (tmp_path / "d").rglob("*") if p.is_file()}
    assert after == before


def test_csv_and_parquet_hold_the_same_rows(talos, tmp_path):
    run(talos, tmp_path / "p", 12)
    run(talos, tmp_path / "c", 12, format="csv")
    assert list((tmp_path / "c" / "data").glob("chunk-*.csv"))
    assert_same_rows(read_dataset(tmp_path / "p")[1], read_dataset(tmp_path / "c")[1])


def test_a_failed_sample_is_a_row_with_its_reason(talos):
    from tracktrav import PhysicsError

    def flaky(terrain, robot, x, y, yaw, **kw):
        if terrain.heights[3, 3] > 0:
            raise PhysicsError("simulation diverged")
        return synthetic_assess(terrain, robot, x, y, yaw, **kw)

    task = SampleTask(robot=talos, evaluator=flaky)
    cols = task(sample_specs(np.arange(12), FeatureRanges(), seed=0))
    bad = ~cols["valid"]
    assert 0 < bad.sum() < 12
    assert all(r == "simulation diverged" for r in cols["reason"][bad])
    assert np.isnan(cols["G"][bad]).all() and np.isfinite(cols["slope"][bad]).all()


def test_bad_generate_input(talos, tmp_path):
    with pytest.raises(InputError, match="samples must be an integer >= 1, got 0"):
        run(talos, tmp_path / "d", 0)
    with pytest.raises(InputError, match="samples must be an integer >= 1, got -5"):
        run(talos, tmp_path / "d", -5)
    with pytest.raises(InputError, match="chunk_size must be an integer >= 1, got 0"):
        run(talos, tmp_path / "d", 5, chunk_size=0)
    with pytest.raises(InputError, match="seed must be an integer >= 0, got -1"):
        run(talos, tmp_path / "d", 5, seed=-1)
    with pytest.raises(InputError, match="unknown method 'magic'; expected one of physics, quasistatic"):
        run(talos, tmp_path / "d", 5, method="magic")
    with pytest.raises(InputError, match="unknown dataset format 'xlsx'; expected one of parquet, csv"):
        run(talos, tmp_path / "d", 5, format="xlsx")
    with pytest.raises(InputError, match="the maximum slope must be < 60 degrees"):
        run(talos, tmp_path / "d", 5, ranges=FeatureRanges(slope=(0, math.radians(89))))
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="exists and is not a folder"):
        run(talos, tmp_path / "f", 5)
    (tmp_path / "e" / "data").mkdir(parents=True)
    with pytest.raises(InputError, match="has a data/ folder but no manifest.json"):
        run(talos, tmp_path / "e", 5)
    with pytest.raises(InputError, match="is not a dataset folder"):
        read_dataset(tmp_path / "nothing")


def test_the_evaluator_is_assess_or_a_callable_with_its_signature(talos, tmp_path):
    """The closed-form stand-in is this test folder's (`_synthetic`), passed as a callable; the
    manifest names it; the old string and anything else that cannot stand in for `tracktrav.assess`
    is refused in one line naming what would be right."""
    run(talos, tmp_path / "d", 3)
    manifest = json.loads((tmp_path / "d" / MANIFEST).read_text())
    assert manifest["evaluator"] == "_synthetic.synthetic_assess"
    assert SampleTask(robot=talos).evaluator == "assess"
    for bad, match in (("synthetic", "unknown evaluator 'synthetic': pass 'assess' or a callable with "
                                     "tracktrav.assess's signature .* tests/_synthetic.py"),
                       (3, "evaluator must be 'assess' or a callable with tracktrav.assess's signature, got int"),
                       (lambda terrain, robot: None, "cannot be called as tracktrav.assess is "
                                                     r"\(terrain, robot, x, y, yaw, \*, method, options\)")):
        with pytest.raises(InputError, match=match) as err:
            run(talos, tmp_path / "e", 3, evaluator=bad)
        assert "\n" not in str(err.value)
        with pytest.raises(InputError, match=match):
            SampleTask(robot=talos, evaluator=bad)


def test_stored_features_are_what_predict_measures_on_the_patch(talos):
    from tracktrav.learn.patches import make_patch
    from tracktrav.learn.window import WindowMeasurer, envelope_geometry, inner_half_size

    task = SampleTask(robot=talos, evaluator=synthetic_assess)
    specs = sample_specs(np.arange(5), FeatureRanges(), seed=9)
    cols = task(specs)
    for k, spec in enumerate(specs):
        patch = make_patch(spec, task.half_size, task.resolution)
        m = WindowMeasurer(patch, talos.reach)
        yaw = cols["yaw_path"][k]
        outer, inner = m.measure(0.0, 0.0, yaw), m.measure(0.0, 0.0, yaw, inner_half_size(talos.reach))
        env = m.envelope(0.0, 0.0, yaw, *envelope_geometry(talos))
        assert cols["slope"][k] == outer.slope[0] and cols["heading"][k] == outer.heading[0]
        assert cols["roughness_inner"][k] == inner.roughness[0] and cols["env_bulge"][k] == env.bulge[0]
        assert cols["env_pitch"][k] == env.pitch[0] and cols["env_roll"][k] == env.roll[0]


def test_quasistatic_mosaic_rows_hold_the_patch_features_and_the_time_per_stage(talos):
    """Quasi-static samples are made and measured in mosaics (`rough_many`, one `WindowMeasurer`
    over the mosaic): the same features as each patch measured alone, to rounding."""
    from tracktrav.learn.samples import STAGE_NAMES, STAGE_MS

    specs = sample_specs(np.arange(66, 72), FeatureRanges(), seed=9)  # across two mosaics
    cols = SampleTask(robot=talos, method="quasistatic")(specs)
    alone = SampleTask(robot=talos, evaluator=synthetic_assess)(specs)  # one patch at a time
    for name in ("slope", "aspect", "roughness", "heading", "slope_inner", "roughness_inner", "heading_inner",
                 "env_pitch", "env_roll", "env_twist", "env_bulge", "yaw_path"):
        np.testing.assert_allclose(cols[name], alone[name], rtol=0, atol=1e-9, err_msg=name)
    assert set(cols[STAGE_MS]) == set(STAGE_NAMES) and all(v > 0 for v in cols[STAGE_MS].values())
    assert cols["valid"].all()
