"""`tracktrav plan`: the files it writes, one-line errors (exit 2), no path (exit 1), the physics check."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tracktrav.cli import main
from tracktrav.cli.plan import parse_point
from tracktrav.errors import InputError
from tracktrav.terrain import Terrain, generators


@pytest.fixture(scope="module")
def plane_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("plan") / "plane.npz"
    generators.plane(size=5.0, resolution=0.05).save(path)
    return path


def test_plan_writes_json_png_and_html(plane_file, tmp_path, capsys):
    out = tmp_path / "p.json"
    status = main(["plan", str(plane_file), "--robot", "talos", "--start", "-1.5,0,0", "--goal", "1.5,0.4",
                   "-o", str(out), "--png", str(tmp_path / "p.png"), "--html", str(tmp_path / "p.html")])
    assert status == 0
    d = json.loads(out.read_text())
    assert d["found"] and d["robot"] == "talos" and d["method"] == "quasistatic"
    first, last = d["waypoints"][0], d["waypoints"][-1]
    assert first["path"] == {"x": -1.5, "y": 0.0, "yaw_deg": 0.0}
    assert math.hypot(last["path"]["x"] - 1.5, last["path"]["y"] - 0.4) <= 0.2 / math.sqrt(2) + 1e-9
    assert len(first["flippers_deg"]) == 4 and all(w["status"] == "rest" for w in d["waypoints"])
    assert d["stats"]["states_evaluated"] > 0 and "search" in d["stats"]["timings_ms"]
    assert d["stats"]["timings_ms"]["total"] == pytest.approx(1e3 * d["stats"]["seconds"]["total"])
    assert (tmp_path / "p.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (tmp_path / "p.html").read_text()
    # one frame per waypoint in the viewer
    assert html.count('"name":"%d"' % (len(d["waypoints"]) - 1)) >= 1
    err = capsys.readouterr().err
    assert "states evaluated" in err and "cache hits" in err


@pytest.mark.parametrize("args, words", [
    (["--goal", "1,north"], "--goal y must be a number of metres, got 'north'"),
    (["--goal", "1,0,east"], "--goal yaw must be a number of degrees, got 'east'"),
    (["--goal", "9,0"], "goal (x=9.000, y=0.000) is off the map"),
    (["--start", "-9,0,0"], "start (x=-9.000, y=0.000) is off the map"),
    (["--weight-g", "-1"], "plan weight G must be >= 0"),
    (["--weight-o", "-0.5"], "plan weight O must be >= 0"),
])
def test_bad_input_is_one_line_and_status_2(plane_file, tmp_path, capsys, args, words):
    base = {"--start": "-1.5,0,0", "--goal": "1.5,0"}
    for flag, value in zip(args[::2], args[1::2]):
        base[flag] = value
    argv = ["plan", str(plane_file), "--robot", "talos", "-o", str(tmp_path / "p.json")]
    for flag, value in base.items():
        argv += [flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "p.json").exists()


def test_parse_point():
    assert parse_point("1,2,90", "--start", True) == (1.0, 2.0, math.pi / 2)
    assert parse_point(" 1 , -2 ", "--goal", False) == (1.0, -2.0)
    with pytest.raises(InputError, match="--start must be X,Y,YAW_DEG"):
        parse_point("1,2", "--start", True)
    with pytest.raises(InputError, match=r"yaw must lie in \[-360, 360\]"):
        parse_point("1,2,400", "--goal", False)


def test_no_path_says_so_and_draws_the_explored_region(tmp_path, capsys):
    t = generators.plane(size=(7.0, 5.0), resolution=0.05)
    x, y = t.xy_grid()
    r = np.hypot(x - 1.8, y)
    dem = tmp_path / "ring.npz"
    Terrain(np.where((r > 1.45) & (r < 1.6), np.nan, t.heights), t.resolution, t.origin).save(dem)
    out = tmp_path / "p.json"
    status = main(["plan", str(dem), "--robot", "talos", "--start", "-2.5,0,0", "--goal", "1.8,0", "-o", str(out),
                   "--headings", "16"])
    assert status == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("tracktrav: no path from (-2.5, 0) to (1.8, 0): ")
    assert (tmp_path / "p_explored.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads(out.read_text())["found"] is False


def test_verify_physics_reports_each_waypoint(plane_file, tmp_path, capsys):
    out = tmp_path / "p.json"
    status = main(["plan", str(plane_file), "--robot", "talos", "--start", "-0.6,0,0", "--goal", "0.6,0",
                   "-o", str(out), "--verify", "physics", "--workers", "1"])
    assert status == 0
    d = json.loads(out.read_text())
    v = d["verify"]
    assert v["method"] == "physics" and v["waypoints"] == len(d["waypoints"])
    # on a plane both stabilisers rest level: no waypoint disagrees by more than the tolerances
    assert v["disagree"] == 0 and v["not_rest"] == 0
    np.testing.assert_allclose(v["check"]["pitch_deg"], 0.0, atol=1.0)
    assert "verify (physics): 0 of" in capsys.readouterr().err
