"""`tracktrav learn` and `tracktrav predict` end to end (real pipeline, tiny sample counts)."""

import json
import math

import pytest

from tracktrav.cli import main
from tracktrav.terrain import generators


def run_cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def learnt(tmp_path_factory):
    """A quasi-static run of 48 samples (the CLI as a user calls it)."""
    out = tmp_path_factory.mktemp("cli") / "talos"
    code = main(["learn", "--robot", "talos", "--samples", "48", "--method", "quasistatic", "--workers", "1",
                 "--chunk", "16", "-o", str(out)])
    assert code == 0
    return out


def test_learn_writes_everything_and_prints_accuracy_and_timings(learnt, capsys):
    names = {p.name for p in learnt.iterdir()}
    assert {"manifest.json", "data", "model.json", "summary.json", "timings.md", "fig9.png"} <= names
    summary = json.loads((learnt / "summary.json").read_text())
    assert summary["method"] == "quasistatic" and summary["samples"] == 48 and summary["valid"] == 48
    assert set(summary["accuracy"]) >= {"G", "O", "A"}
    stages = summary["this_run"]["stage_ms"]  # where the time went
    assert set(stages) == {"patch", "features", "solve", "rows", "write"} and min(stages.values()) > 0
    # one worker: the stages are parts of the run's own time (and the first chunk's of the run's)
    assert sum(stages.values()) <= summary["this_run"]["wall_ms"]
    assert not [key for key in summary["this_run"] if "seconds" in key]  # one time unit: ms
    first = summary["this_run"]["first_chunk_stage_ms"]
    assert all(0 < first[k] <= stages[k] for k in stages)
    # a rerun resumes: nothing left to evaluate, same model inputs
    code, out, err = run_cli(capsys, "learn", "--robot", "talos", "--samples", "48", "--method", "quasistatic",
                             "--workers", "1", "--chunk", "16", "--no-figure", "-o", learnt)
    assert code == 0, err
    assert "48 already there, 0 evaluated now" in out
    assert "held-out accuracy" in out and "Stabilisation" in out and "paper ms" in out


def test_predict_prints_one_json_object(learnt, tmp_path, capsys):
    dem = tmp_path / "slope.npz"
    generators.plane(6.0, 0.05, slope=math.radians(10)).save(dem)
    code, out, err = run_cli(capsys, "predict", dem, "--model", learnt / "model.json", "--x", 0.5, "--y", -0.2,
                             "--yaw", 30, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["features"]["slope_deg"] == pytest.approx(10.0, abs=1e-6)
    assert d["features"]["heading_deg"] == pytest.approx(30.0, abs=1e-6)
    assert set(d["predictions"]) >= {"G", "O", "A", "flipper_front_left_deg"}
    assert d["valid"] and d["robot"] == "talos"
    code, out, err = run_cli(capsys, "predict", dem, "--model", learnt / "model.json", "--x", 0, "--y", 0)
    assert code == 0 and "slope 10.00 deg" in out and "flipper_rear_right_deg" in out


def test_predict_outside_the_ranges_warns_on_stderr(learnt, tmp_path, capsys):
    dem = tmp_path / "steep.npz"
    generators.plane(6.0, 0.05, slope=math.radians(45)).save(dem)
    code, out, err = run_cli(capsys, "predict", dem, "--model", learnt / "model.json", "--x", 0, "--y", 0, "--json")
    assert code == 0
    assert err.startswith("tracktrav: warning: 1 of 1 states have terrain features outside")
    assert json.loads(out)["in_range"] is False


@pytest.mark.parametrize("args, message", [
    (["--samples", "0"], "samples must be an integer >= 1, got 0"),
    (["--samples", "-3"], "samples must be an integer >= 1, got -3"),
    (["--slope-max", "90"], "the maximum slope must be < 60 degrees"),
    (["--roughness-max", "1.0"], "the maximum roughness must be <= 0.339 m"),
    (["--engine", "spark"], "unknown engine 'spark'; expected one of local, ray"),
    (["--method", "guess"], "unknown method 'guess'"),
    (["--band-levels", "0", "0.9"], "band levels must satisfy 0 < LOW < HIGH < 1 (quantile levels, e.g. 0.1 0.9), "
                                    "got 0 0.9"),
    (["--band-levels", "0.1", "1.5"], "got 0.1 1.5"),
    (["--band-levels", "0.9", "0.1"], "got 0.9 0.1"),
    (["--band-levels", "-0.2", "0.5"], "got -0.2 0.5"),
])
def test_learn_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    code, out, err = run_cli(capsys, "learn", "--samples", "4", "--workers", "1", "-o", tmp_path / "d", *args)
    assert code == 2
    assert err.startswith("tracktrav: error: ") and message in err and err.count("\n") == 1
    assert not (tmp_path / "d").exists()


def test_learn_into_a_folder_of_another_robot_or_seed_refuses(learnt, capsys):
    before = (learnt / "manifest.json").read_text()
    for extra in (["--robot", "scout"], ["--seed", "5"]):
        code, out, err = run_cli(capsys, "learn", "--samples", "48", "--method", "quasistatic", "--workers", "1",
                                 "-o", learnt, *extra)
        assert code == 2 and "holds a dataset made with other settings" in err and err.count("\n") == 1
    assert (learnt / "manifest.json").read_text() == before


def test_unreachable_ray_address_from_the_cli(tmp_path, capsys):
    pytest.importorskip("ray")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code, out, err = run_cli(capsys, "learn", "--samples", "4", "--engine", "ray", "--address", f"127.0.0.1:{port}",
                             "-o", tmp_path / "d")
    assert code == 2 and f"cannot reach the Ray cluster at '127.0.0.1:{port}'" in err and err.count("\n") == 1


def test_predict_with_another_robot_or_a_bad_model_is_one_line(learnt, tmp_path, capsys):
    dem = tmp_path / "flat.npz"
    generators.plane(6.0, 0.05).save(dem)
    code, out, err = run_cli(capsys, "predict", dem, "--model", learnt / "model.json", "--robot", "scout",
                             "--x", 0, "--y", 0)
    assert code == 2 and "trained for robot talos" in err and err.count("\n") == 1
    (tmp_path / "m.json").write_text("{}")
    code, out, err = run_cli(capsys, "predict", dem, "--model", tmp_path / "m.json", "--x", 0, "--y", 0)
    assert code == 2 and "is not a tracktrav mobility model" in err
    code, out, err = run_cli(capsys, "predict", dem, "--model", learnt / "model.json", "--x", 2.9, "--y", 0)
    assert code == 2 and "too near the terrain edge" in err
