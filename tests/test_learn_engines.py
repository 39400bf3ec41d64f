"""Execution engines: a local process pool and a real local Ray instance give the same dataset."""

import socket

import numpy as np
import pytest

from _synthetic import synthetic_assess
from tracktrav import InputError, RobotModel
from tracktrav.learn.dataset import read_dataset
from tracktrav.learn.engines import LocalEngine, check_workers, make_engine, split
from tracktrav.learn.patches import FeatureRanges, sample_specs
from tracktrav.learn.run import generate
from tracktrav.learn.samples import SampleTask

TIMING = {f"t_{s}" for s in ("stabilize", "articulate", "G", "O", "A", "total")}


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


def same(a, b):
    for k in a:
        if k in TIMING:
            continue
        if a[k].dtype == object:
            assert list(a[k]) == list(b[k]), k
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_split_is_contiguous_and_balanced():
    parts = split(list(range(10)), 3)
    assert [len(p) for p in parts] == [3, 4, 3]
    assert sum(parts, []) == list(range(10))
    assert split([1, 2], 5) == [[1], [2]]


def test_local_pool_matches_in_process_evaluation(talos, tmp_path):
    generate(talos, tmp_path / "one", 30, evaluator=synthetic_assess, workers=1, chunk_size=7)
    generate(talos, tmp_path / "two", 30, evaluator=synthetic_assess, workers=2, chunk_size=7)
    same(read_dataset(tmp_path / "one")[1], read_dataset(tmp_path / "two")[1])


def test_engine_yields_chunks_in_order(talos):
    task = SampleTask(robot=talos, evaluator=synthetic_assess)
    specs = sample_specs(np.arange(9), FeatureRanges(), seed=0)
    with LocalEngine(1) as engine:
        out = list(engine.map_chunks(task, [specs[:4], specs[4:6], specs[6:]]))
    assert [list(c["index"]) for c in out] == [[0, 1, 2, 3], [4, 5], [6, 7, 8]]


@pytest.mark.slow
def test_ray_engine_on_a_real_local_instance_matches_local(talos, tmp_path):
    """The stand-in evaluator lives in tests/, which Ray's workers cannot import: cloudpickle sends
    its module by value (what a user does for an evaluator outside an installed package)."""
    pytest.importorskip("ray")
    import ray
    import ray.cloudpickle

    import _synthetic

    generate(talos, tmp_path / "local", 24, evaluator=synthetic_assess, workers=1, chunk_size=6)
    ray.cloudpickle.register_pickle_by_value(_synthetic)
    try:
        _, stats = generate(talos, tmp_path / "ray", 24, evaluator=synthetic_assess, engine="ray", workers=2,
                            chunk_size=6)
    finally:
        ray.cloudpickle.unregister_pickle_by_value(_synthetic)
    assert stats.written == 24
    same(read_dataset(tmp_path / "local")[1], read_dataset(tmp_path / "ray")[1])
    assert not ray.is_initialized()  # the instance it started is shut down


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_ray_address_is_one_line(talos, tmp_path):
    pytest.importorskip("ray")
    port = _closed_port()
    with pytest.raises(InputError) as err:
        generate(talos, tmp_path / "d", 4, evaluator=synthetic_assess, engine="ray", address=f"127.0.0.1:{port}")
    text = str(err.value)
    assert f"cannot reach the Ray cluster at '127.0.0.1:{port}'" in text and "ray start --head" in text
    assert "\n" not in text
    with pytest.raises(InputError, match="Ray address 'host:port:x' must be host:port"):
        make_engine("ray", 1, "host:port:x")


def test_bad_engine_input():
    with pytest.raises(InputError, match="unknown engine 'dask'; expected one of local, ray"):
        make_engine("dask")
    with pytest.raises(InputError, match="--address applies to the ray engine only"):
        make_engine("local", 1, "10.0.0.1:6379")
    with pytest.raises(InputError, match="workers must be an integer >= 1, got 0"):
        check_workers(0)
    with pytest.raises(InputError, match="workers must be an integer >= 1, got 2.5"):
        check_workers(2.5)
    assert check_workers(None) >= 1


def test_physics_samples_are_the_same_in_process_and_in_the_pool(talos, tmp_path):
    generate(talos, tmp_path / "one", 4, workers=1, chunk_size=4)
    generate(talos, tmp_path / "two", 4, workers=2, chunk_size=4)
    a, b = read_dataset(tmp_path / "one")[1], read_dataset(tmp_path / "two")[1]
    same(a, b)
    assert a["valid"].all() and (a["t_stabilize"] > 0).all()
