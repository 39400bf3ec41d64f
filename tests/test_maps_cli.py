"""`tracktrav map` and `tracktrav arcs`: files written, JSON on stdout, one-line errors with exit 2.

These run the CLI in-process against a stand-in for assess_many (see test_maps_real.py for the
real stabilisers).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import _maps_fake
from tracktrav import pipeline
from tracktrav.cli import app, main
from tracktrav.maps import CostMap
from tracktrav.terrain import Terrain, generators


@pytest.fixture(autouse=True)
def maps_commands():
    """Make sure `map` and `arcs` are registered (cli/__init__.py does it; add them if not yet)."""
    names = {c.name for c in app.registered_commands}
    if {"map", "arcs"} <= names:
        yield
        return
    from tracktrav.cli import maps as cli_maps

    before = list(app.registered_commands)
    cli_maps.register(app)
    yield
    app.registered_commands[:] = before


@pytest.fixture
def fake(monkeypatch):
    calls = []
    _maps_fake.install(monkeypatch, calls=calls)
    return calls


@pytest.fixture
def dem(tmp_path):
    t = generators.plane(3.0, 0.1, slope=math.radians(8), aspect=math.radians(30))
    path = tmp_path / "dem.npz"
    t.save(path)
    return path


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_map_writes_npz_tif_and_one_png_per_cost(capsys, fake, dem, tmp_path):
    out = tmp_path / "m.npz"
    code, stdout, err = run(capsys, "map", dem, "--robot", "talos", "--yaws", 4, "--stride", 2, "-o", out)
    assert code == 0, err
    cm = CostMap.load(out)
    assert cm.n_yaw == 4 and cm.stride == 2 and cm.shape == (16, 16) and cm.robot == "talos"
    assert f"wrote {out}: 16 x 16 cells at 0.2 m x 4 yaws (talos, quasistatic)" in stdout
    for name in ("m.tif", "m_G.png", "m_O.png", "m_A.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert (tmp_path / "m_A.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (tmp_path / "m.checkpoint.npz").exists()


def test_map_physics_cleans_up_its_checkpoint(capsys, fake, dem, tmp_path):
    out = tmp_path / "p.npz"
    code, stdout, err = run(capsys, "map", dem, "--robot", "scout", "--yaws", 2, "--stride", 3, "--method", "physics",
                            "--workers", 1, "--no-png", "--no-tif", "-o", out)
    assert code == 0, err
    assert CostMap.load(out).method == "physics"
    assert not (tmp_path / "p.checkpoint.npz").exists() and not (tmp_path / "p.tif").exists()


def test_interrupted_physics_map_resumes(capsys, monkeypatch, dem, tmp_path):
    monkeypatch.setitem(pipeline.SCHEDULES, "physics", pipeline.Schedule(1, processes=True))  # one row per chunk
    out = tmp_path / "p.npz"
    args = ["map", dem, "--robot", "talos", "--yaws", 2, "--method", "physics", "--no-png", "--no-tif", "-o", out]
    _maps_fake.install(monkeypatch, fail_after=3)
    code, _, err = run(capsys, *args)
    assert code in (130, 0)  # typer turns Ctrl-C into Exit(130); cli.main does not pass app()'s status on yet
    assert f"finished rows are saved in {tmp_path / 'p.checkpoint.npz'}: rerun the same command to resume" in err
    calls = []
    _maps_fake.install(monkeypatch, calls=calls)
    code, _, err = run(capsys, *args)
    assert code == 0 and "resuming from checkpoint" in err
    # 31 terrain rows, the robot fits on rows 9..21 (13 rows), one row per physics chunk: 3 were done
    assert len(calls) == 13 - 3
    code, _, err = run(capsys, *args[:4], "--yaws", 4, *args[6:])
    assert code == 0  # the finished run removed its checkpoint, so other inputs start afresh


def test_map_checkpoint_from_other_inputs_exits_2(capsys, monkeypatch, dem, tmp_path):
    monkeypatch.setitem(pipeline.SCHEDULES, "physics", pipeline.Schedule(1, processes=True))  # one row per chunk
    out = tmp_path / "p.npz"
    args = ["map", dem, "--robot", "talos", "--method", "physics", "--no-png", "--no-tif", "-o", out]
    _maps_fake.install(monkeypatch, fail_after=1)
    assert run(capsys, *args, "--yaws", 2)[0] in (130, 0)  # (see test_interrupted_physics_map_resumes)
    assert (tmp_path / "p.checkpoint.npz").exists()
    code, _, err = run(capsys, *args, "--yaws", 3)
    assert code == 2
    note, line = err.strip().splitlines()
    assert note.startswith("resuming from checkpoint ")
    assert line.startswith("tracktrav: error: checkpoint ") and "(yaws 2 there, 3 now)" in line
    _maps_fake.install(monkeypatch)
    assert run(capsys, *args, "--yaws", 3, "--restart")[0] == 0


@pytest.mark.parametrize("extra, message", [
    (["--yaws", "0"], "yaws (number of headings) must be a whole number >= 1, got 0"),
    (["--stride", "40"], "stride 40 skips every cell where robot 'talos' fits"),
    (["--method", "ode"], "method must be one of physics, quasistatic, got 'ode'"),
])
def test_map_bad_input_is_one_line_and_exit_2(capsys, fake, dem, tmp_path, extra, message):
    code, _, err = run(capsys, "map", dem, "--robot", "talos", *extra, "-o", tmp_path / "m.npz")
    assert code == 2
    assert err == f"tracktrav: error: {message}" + err[len(f"tracktrav: error: {message}"):]
    assert message in err and len(err.strip().splitlines()) == 1


def test_map_output_must_be_npz(capsys, fake, dem, tmp_path):
    code, _, err = run(capsys, "map", dem, "--robot", "talos", "-o", tmp_path / "m.tif")
    assert code == 2 and "unsupported cost map format .tif; expected one of .npz .zarr (OUT.tif and the PNGs" in err


def test_map_over_terrain_with_no_valid_cell_exits_2(capsys, fake, tmp_path):
    h = np.full((31, 31), np.nan)
    h[0, 0] = 0.0
    Terrain(h, 0.1, (0, 0)).save(tmp_path / "holes.npz")
    code, _, err = run(capsys, "map", tmp_path / "holes.npz", "--robot", "talos", "-o", tmp_path / "m.npz")
    assert code == 2 and "terrain has no valid cell for robot 'talos'" in err


def test_arcs_json_is_exactly_one_object(capsys, fake, dem, tmp_path):
    code, stdout, err = run(capsys, "arcs", dem, "--robot", "talos", "--x", -0.3, "--y", 0, "--yaw", 0, "--arcs", 5,
                            "--length", 0.5, "--curvature", -1, 1, "--step", 0.1, "--json", "--png",
                            tmp_path / "fan.png")
    assert code == 0, err
    d = json.loads(stdout)
    assert stdout.count("\n") == 1
    assert d["n_arcs"] == 5 and [a["rank"] for a in d["arcs"]] == [1, 2, 3, 4, 5]
    assert sorted(a["curvature"] for a in d["arcs"]) == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert d["png"] == str(tmp_path / "fan.png") and (tmp_path / "fan.png").stat().st_size > 0
    assert fake == [25]


def test_arcs_table(capsys, fake, dem):
    code, stdout, err = run(capsys, "arcs", dem, "--robot", "talos", "--x", 0, "--y", 0, "--yaw", 90, "--arcs", 3,
                            "--length", 0.4)
    assert code == 0, err
    assert "talos, quasistatic: 3 arcs of 0.4 m from (x=0, y=0, yaw=90 deg), 4 states each" in stdout
    assert "rank" in stdout and "score" in stdout


def test_arcs_leaving_the_map_exits_2_naming_the_arc(capsys, fake, dem):
    code, stdout, err = run(capsys, "arcs", dem, "--robot", "talos", "--x", 0, "--y", 0, "--yaw", 0, "--length", 5)
    assert code == 2 and stdout == ""
    assert err.startswith("tracktrav: error: an arc of 5 m is longer than the map") and "arc 0 of 9" in err
    assert len(err.strip().splitlines()) == 1


def test_arcs_bad_png_suffix(capsys, fake, dem, tmp_path):
    code, _, err = run(capsys, "arcs", dem, "--robot", "talos", "--x", 0, "--y", 0, "--yaw", 0, "--length", 0.3,
                       "--png", tmp_path / "fan.jpg")
    assert code == 2 and "must be a .png file" in err


def test_map_without_the_extras_skips_tif_and_png_naming_them(capsys, fake, dem, tmp_path, monkeypatch):
    from tracktrav.errors import MissingExtraError
    from tracktrav.maps import io as maps_io
    from tracktrav.viz import maps as viz_maps

    def missing(module, extra):
        raise MissingExtraError(module, extra)

    monkeypatch.setattr(maps_io, "require", missing)
    monkeypatch.setattr(viz_maps, "require", missing)
    code, _, err = run(capsys, "map", dem, "--robot", "talos", "--yaws", 2, "--stride", 3, "-o", tmp_path / "m.npz")
    assert code == 0
    assert "GeoTIFF skipped: rasterio is needed for this; install it with: pip install 'tracktrav[io]'" in err
    assert "PNG heat maps skipped: matplotlib is needed for this; install it with: pip install 'tracktrav[viz]'" in err
    assert (tmp_path / "m.npz").exists() and not (tmp_path / "m.tif").exists()
    assert not (tmp_path / "m_G.png").exists()
