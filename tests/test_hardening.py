"""Issue 15, one test per class: bad input is refused in one line, nothing hangs, nothing runs away
with memory, nothing is half-written, no worker outlives its parent."""

from __future__ import annotations

import dataclasses
import errno
import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tracktrav import RobotModel, assess, assess_many
from tracktrav._files import atomic_output, check_output_path
from tracktrav.cli import main
from tracktrav.errors import InputError, PhysicsError, quote
from tracktrav.options import AssessOptions
from tracktrav.robot import load_robot, robot_from_yaml
from tracktrav.terrain import Terrain, generators

SRC = str(Path(__file__).resolve().parents[1] / "src")
TALOS = (Path(SRC) / "tracktrav" / "robot" / "presets" / "talos.yaml").read_text()


def run(capsys, *args):
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def one_line_error(code, err, *needles):
    """Exit status 2 and exactly one stderr line starting with 'tracktrav: error:' holding ``needles``."""
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("tracktrav: error:"), (code, err)
    for needle in needles:
        assert needle in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def dem(tmp_path):
    path = tmp_path / "plane.npz"
    generators.plane(4.0, 0.05).save(path)
    return path


# ---------------------------------------------------------------- hangs and runaway memory
def alias_bomb(field: str) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]" for k in range(1, 9)]
    return TALOS.replace("name: talos", "\n".join(lines) + f"\n{field}: *a8" + ("\nname: talos" if field != "name" else ""))


@pytest.mark.parametrize("field", ["name", "description"])
def test_yaml_alias_bomb_is_refused_at_once(field):
    t0 = time.thread_time()  # CPU time: expanding the bomb would take minutes of it, a refusal milliseconds
    with pytest.raises(InputError, match=r"aliases \(\*name\) are not allowed") as info:
        robot_from_yaml(alias_bomb(field))
    assert time.thread_time() - t0 < 1.0 and len(str(info.value)) < 200


def test_alias_bomb_through_learn_is_one_line(capsys, tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(alias_bomb("description"))
    code, _, err = run(capsys, "learn", "-o", tmp_path / "out", "--robot", path, "--samples", 2, "--no-figure")
    one_line_error(code, err, "aliases")
    assert not (tmp_path / "out").exists()


def test_every_quoted_value_is_truncated():
    huge = "x" * 100_000
    with pytest.raises(InputError) as info:
        robot_from_yaml(TALOS.replace("mass: ", f"mass: '{huge}' #", 1))
    assert len(str(info.value)) < 250 and str(info.value).count("x") < 80
    assert len(quote(list(range(10**6)))) <= 60 and len(quote("y" * 10**6)) == 60
    assert len(quote(10**5000)) <= 60  # beyond Python's int-to-str limit: no ValueError


@pytest.mark.parametrize("increment", ["1.0e-300", "1.0e-7", "1e-7", "0.001"])  # 1e-7: a number, not text
def test_tiny_flipper_increment_is_refused(increment):
    text = TALOS.replace("increment_deg: 2.0", f"increment_deg: {increment}", 1)
    assert text != TALOS
    with pytest.raises(InputError, match="increment_deg' must be >= "):
        robot_from_yaml(text)


def test_articulation_caps_its_loop_for_a_model_built_in_code():
    from tracktrav.physics.articulate import _check_step_count

    robot = load_robot("talos")
    tiny = dataclasses.replace(robot, flippers=tuple(dataclasses.replace(f, increment=1e-300) for f in robot.flippers))
    f = np.array([f.start for f in tiny.flippers])
    with pytest.raises(InputError, match="more than 10000 steps"):
        _check_step_count(tiny, f, np.full(len(f), 1e-300), np.array([g.limits[1] for g in tiny.flippers]))


@pytest.mark.parametrize("args, needle", [
    (("terrain", "make", "plane", "--size", "1e6", "--resolution", "0.001"), "would need"),
    (("arcs", "{dem}", "--robot", "talos", "--x", 0, "--y", 0, "--yaw", 0, "--step", "1e-12"), "at most 100000"),
    (("arcs", "{dem}", "--robot", "talos", "--x", 0, "--y", 0, "--yaw", 0, "--arcs", "1000000000"), "at most 10000"),
    (("learn", "--resolution", "1e-6", "--samples", 2, "--no-figure"), "resolution must be in"),
    (("learn", "--resolution", "0.001", "--chunk", "100000", "--samples", 2, "--no-figure"), "would need"),
])
def test_size_caps_say_what_they_would_need(capsys, tmp_path, dem, args, needle):
    args = [str(a).replace("{dem}", str(dem)) for a in args]
    if args[0] == "learn":
        args += ["-o", str(tmp_path / "out")]
    else:
        args += ["-o", str(tmp_path / "t.npz")] if args[0] == "terrain" else []
    code, _, err = run(capsys, *args)
    one_line_error(code, err, needle)
    assert not (tmp_path / "out").exists() and not (tmp_path / "t.npz").exists()


def test_npz_header_claiming_a_huge_grid_is_refused_before_reading(tmp_path):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (200_000, 200_000)})
    path = tmp_path / "huge.npz"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("heights.npy", header.getvalue())  # the header alone: the data is never read
        for key, value in (("resolution", np.float64(0.05)), ("origin", np.zeros(2))):
            buf = io.BytesIO()
            np.save(buf, value)
            z.writestr(f"{key}.npy", buf.getvalue())
    with pytest.raises(InputError, match=r"200000 x 200000\) would need 1.16 TiB"):
        Terrain.load(path)


# ---------------------------------------------------------------- a batch dies for one state
def test_any_exception_in_one_physics_state_leaves_the_rest(monkeypatch):
    from tracktrav.physics import batch as physics_batch

    real = physics_batch.stable_state

    def flaky(terrain, robot, x, y, yaw, options):
        if x > 0.05:
            raise OverflowError("math range error")
        return real(terrain, robot, x, y, yaw, options)

    monkeypatch.setattr(physics_batch, "stable_state", flaky)
    batch = assess_many(generators.plane(4.0, 0.05), load_robot("talos"), [[0, 0, 0], [0.1, 0, 0]],
                        method="physics", workers=1)
    assert batch.valid.tolist() == [True, False]
    assert batch.reason[1] == "OverflowError: math range error"


def test_huge_finite_coordinates_are_invalid_rows_and_one_line_errors(capsys, dem):
    batch = assess_many(Terrain.load(dem), load_robot("talos"), [[5e307, 0, 0], [0, 0, 0]], method="physics", workers=1)
    assert batch.valid.tolist() == [False, True] and "too near the terrain edge or outside it" in batch.reason[0]
    code, _, err = run(capsys, "assess", dem, "--robot", "talos", "--x", "1e308", "--y", 0)
    one_line_error(code, err, "--x", "within +/-1e+09 m")


@pytest.mark.parametrize("option, value", [("timestep", 1.0), ("max_steps", 10**9), ("friction", float("inf")),
                                           ("flipper_tolerance", 0.0), ("clearance_spacing", 1e-9)])
def test_options_are_bounded(option, value):
    with pytest.raises(InputError, match=f"option {option} must be"):
        AssessOptions(**{option: value})


def test_a_robot_that_fell_through_is_invalid_with_its_reason():
    unstable = AssessOptions()
    object.__setattr__(unstable, "timestep", 1.0)  # what the bounds now refuse: the divergence of issue 15
    batch = assess_many(generators.plane(4.0, 0.05), load_robot("talos"), [[0, 0, 0]], method="physics",
                        options=unstable, workers=1)
    assert not batch.valid[0] and "fell through the terrain" in batch.reason[0]


# ---------------------------------------------------------------- processes and files
ORPHAN_SCRIPT = textwrap.dedent("""
    import os, sys, time
    sys.path.insert(0, {src!r})
    kind = sys.argv[1]
    if kind == "fork":
        import multiprocessing
        from tracktrav._procs import kill_forked_children_with_parent
        kill_forked_children_with_parent()
        ctx = multiprocessing.get_context("fork")
    else:
        import multiprocessing
        from tracktrav._procs import die_with_parent
        ctx = multiprocessing.get_context("spawn")
    from concurrent.futures import ProcessPoolExecutor

    def pid(_):
        time.sleep(0.2)  # every worker gets a task
        return os.getpid()

    if __name__ == "__main__":
        kw = {{}} if kind == "fork" else dict(initializer=die_with_parent, initargs=(os.getpid(),))
        pool = ProcessPoolExecutor(2, mp_context=ctx, **kw)
        pids = sorted(set(pool.map(pid, range(8))))
        print(" ".join(map(str, pids)), flush=True)
        time.sleep(60)
""")


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie is dead
        return fh.read().split(")")[-1].split()[0] != "Z"


def _children(pid) -> list[int]:
    """Pids of the direct children of ``pid``."""
    return [int(p) for p in subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout.split()]


def _wait_for_workers(job, n=2, timeout=120.0) -> list[int]:
    """The children of the running ``job`` once it has at least ``n`` (or what it has at the timeout)."""
    deadline, workers = time.time() + timeout, []
    while len(workers) < n and time.time() < deadline and job.poll() is None:
        time.sleep(0.2)
        workers = _children(job.pid)
    return workers


def _all_end(pids, timeout=60.0) -> bool:
    """Whether every process in ``pids`` has ended within ``timeout`` seconds."""
    deadline = time.time() + timeout
    while any(_alive(p) for p in pids) and time.time() < deadline:
        time.sleep(0.1)
    return not any(_alive(p) for p in pids)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.parametrize("kind, sig", [("fork", signal.SIGKILL), pytest.param("spawn", signal.SIGKILL, marks=pytest.mark.slow),
                                       ("fork", signal.SIGTERM)])
def test_workers_die_with_their_parent(tmp_path, kind, sig):
    script = tmp_path / "parent.py"
    script.write_text(ORPHAN_SCRIPT.format(src=SRC))
    parent = subprocess.Popen([sys.executable, str(script), kind], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        assert pids and all(_alive(p) for p in pids)
        parent.send_signal(sig)
        parent.wait(60)  # at once when idle; a loaded 2-core machine may take seconds
        assert _all_end(pids)
    finally:
        parent.kill()
        parent.wait()
        parent.stdout.close()


def _learn(capsys, out, *extra):
    return run(capsys, "learn", "-o", out, "--samples", 24, "--chunk", 8, "--method", "quasistatic", "--no-figure",
               "--workers", 1, "--format", "csv", *extra)


@pytest.mark.parametrize("damage", ["empty", "truncated", "no index"])
def test_a_damaged_chunk_is_named_and_repaired(capsys, tmp_path, damage):
    out = tmp_path / "ds"
    assert _learn(capsys, out)[0] == 0
    chunk = out / "data" / "chunk-00000008.csv"
    original = chunk.read_text()
    if damage == "empty":
        chunk.write_text("")
    elif damage == "truncated":
        chunk.write_text(original[:len(original) // 2])
    else:
        chunk.write_text(original.replace("index,", "idx,", 1))
    code, _, err = _learn(capsys, out)
    one_line_error(code, err, str(chunk), "--repair")
    code, _, err = _learn(capsys, out, "--repair")
    assert code == 0, err
    def rows(text):  # timing columns (t_*) aside, the rows are the same again: the dataset is seeded
        lines = [line.split(",") for line in text.splitlines()]
        keep = [k for k, name in enumerate(lines[0]) if not name.startswith("t_")]
        return [[cells[k] for k in keep] for cells in lines]

    assert rows(chunk.read_text()) == rows(original)
    assert (out / "damaged" / chunk.name).is_file()


def test_a_second_writer_is_refused_and_a_stale_lock_taken_over(capsys, tmp_path):
    out = tmp_path / "ds"
    out.mkdir()
    (out / ".lock").write_text(str(os.getppid()))  # a live process that is not this one
    code, _, err = _learn(capsys, out)
    one_line_error(code, err, "being written by another process", str(os.getppid()))
    assert sorted(p.name for p in out.iterdir()) == [".lock"]
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (out / ".lock").write_text(str(dead.pid))
    assert _learn(capsys, out)[0] == 0
    assert not (out / ".lock").exists() and (out / "manifest.json").is_file()


def test_a_write_that_fails_half_way_leaves_the_previous_file(tmp_path, monkeypatch):
    from tracktrav.terrain.io import npz as terrain_npz

    path = tmp_path / "t.npz"
    generators.plane(2.0, 0.1).save(path)
    before = path.read_bytes()

    def full_disk(terrain, target, **layers):
        Path(target).write_bytes(b"PK\x03\x04 half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(terrain_npz, "write_npz", full_disk)  # the writer the format table calls
    with pytest.raises(InputError, match="cannot write terrain file .*: no space left on device"):
        generators.plane(3.0, 0.1).save(path)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["t.npz"]


def test_a_map_replaces_the_previous_one_only_when_complete(tmp_path, monkeypatch):
    with atomic_output(tmp_path / "m.npz", "cost map") as tmp:
        tmp.write_bytes(b"first")
    with pytest.raises(RuntimeError), atomic_output(tmp_path / "m.npz", "cost map") as tmp:
        tmp.write_bytes(b"sec")
        raise RuntimeError("killed half-way")
    assert (tmp_path / "m.npz").read_bytes() == b"first" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("extra, needle", [(("--resolution", "0"), "resolution must be in"),
                                           (("--resolution", "nan"), "resolution must be finite"),
                                           (("--workers", "0"), "workers must be an integer >= 1"),
                                           (("--engine", "foo"), "unknown engine 'foo'"),
                                           (("--address", "h:1"), "--address applies to the ray engine only")])
def test_learn_checks_every_argument_before_creating_anything(capsys, tmp_path, extra, needle):
    out = tmp_path / "a" / "b"
    code, _, err = run(capsys, "learn", "-o", out, "--samples", 2, "--no-figure", *extra)
    one_line_error(code, err, needle)
    assert list(tmp_path.iterdir()) == []


def test_mujoco_warnings_go_into_the_error_not_a_file(tmp_path, monkeypatch, capfd):
    import mujoco

    from tracktrav.physics import guards

    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body>'
                                           '</worldbody></mujoco>')
    data = mujoco.MjData(model)
    before = guards.warning_counts(data)
    data.qpos[:3] = 1e300
    mujoco.mj_step(model, data)
    with pytest.raises(PhysicsError, match=r"MuJoCo raised mjWARN_BADQPOS .*\(Nan, Inf or huge value in QPOS"):
        guards.check_step(data, before, {"x": 0.0})
    assert list(tmp_path.iterdir()) == [] and "WARNING" not in capfd.readouterr().err


# ---------------------------------------------------------------- tracebacks that should be one line
@pytest.mark.parametrize("where", ["missing/x", "parentfile/x", "folder"])
@pytest.mark.parametrize("command", ["export", "make", "render", "arcs", "assess", "convergence"])
def test_output_paths_are_one_line_errors(capsys, tmp_path, dem, where, command):
    (tmp_path / "parentfile").write_text("x")
    (tmp_path / "folder").mkdir()
    suffix = {"export": ".xml", "make": ".npz"}.get(command, ".png")
    target = tmp_path / where
    target = target if where == "folder" else target.with_suffix(suffix)
    xy = ["--x", 0, "--y", 0]
    args = {"export": ["robot", "export", "talos", "-o", target],
            "make": ["terrain", "make", "plane", "-o", target],
            "render": ["render", dem, *xy, "--method", "quasistatic", "-o", target],
            "arcs": ["arcs", dem, "--robot", "talos", *xy, "--yaw", 0, "--png", target],
            "assess": ["assess", dem, *xy, "--method", "quasistatic", "--png", target],
            "convergence": ["assess", dem, *xy, "--convergence", target]}[command]
    code, _, err = run(capsys, *args)
    line = one_line_error(code, err)
    assert any(s in line for s in ("does not exist", "is a file, not a folder", "is a folder", "must be a .png"))


def test_check_output_path_refuses_devices():
    with pytest.raises(InputError, match="not a regular file"):
        check_output_path("/dev/null")


@pytest.mark.parametrize("edit, needle", [
    (lambda t: t.replace("mass: ", "mass: 1e300 #", 1), "magnitude <= 1e+06"),
    (lambda t: t.replace("mass: ", "mass: " + "9" * 401 + " #", 1), "magnitude <= 1e+06"),
    (lambda t: t.replace("mass: ", "mass: " + "9" * 5000 + " #", 1), "cannot be read"),
    (lambda t: t.replace("size: [0.44", "size: [1e300", 1), "field 'chassis.size' must be a list of 3 finite"),
    (lambda t: t + "deep: " + "[" * 5000 + "]" * 5000 + "\n", "not valid YAML"),
    (lambda t: t + "deep:\n" + "".join("  " * k + f"k{k}:\n" for k in range(1, 200)), "nested more than 64"),
])
def test_robot_file_overflow_and_parsing_are_one_line(tmp_path, edit, needle):
    with pytest.raises(InputError, match=needle.replace("+", r"\+").replace("(", r"\(")) as info:
        robot_from_yaml(edit(TALOS))
    assert "\n" not in str(info.value) and len(str(info.value)) < 300


def test_non_utf8_and_folder_robot_files(tmp_path):
    (tmp_path / "bad.yaml").write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        load_robot(tmp_path / "bad.yaml")
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(InputError, match="is a folder, not a .yaml file"):
        load_robot(tmp_path / "dir.yaml")


@pytest.mark.parametrize("arrays, needle", [
    (dict(heights=np.full((3, 3), 1e308), resolution=0.1, origin=[0, 0]), "heights must lie within"),
    (dict(heights=np.array([["1", "2"], ["3", "4"]]), resolution=0.1, origin=[0, 0]), "'heights' must be numbers"),
    (dict(heights=np.ones((3, 3)), resolution="0.1", origin=[0, 0]), "'resolution' must be numbers"),
    (dict(heights=np.ones((3, 3)) * (1 + 1j), resolution=0.1, origin=[0, 0]), "got dtype complex128"),
    (dict(heights=np.ones((3, 3)), resolution=1e308, origin=[0, 0]), "resolution must lie in"),
    (dict(heights=np.ones((3, 3)), resolution=0.1, origin=[1e300, 0]), "origin must be two finite numbers"),
])
def test_dem_values_are_checked(tmp_path, arrays, needle):
    np.savez(tmp_path / "d.npz", **arrays)
    with pytest.raises(InputError, match=needle):
        Terrain.load(tmp_path / "d.npz")
    with pytest.raises(InputError, match="real numbers"):
        Terrain(np.ones((3, 3)) * 1j, 0.1, (0, 0))


def test_random_bytes_are_not_given_numpys_pickle_advice(tmp_path):
    (tmp_path / "r.npz").write_bytes(np.random.default_rng(0).bytes(3000))
    with pytest.raises(InputError, match=r"not an \.npz \(zip\) archive") as info:
        Terrain.load(tmp_path / "r.npz")
    assert "pickle" not in str(info.value)


@pytest.mark.parametrize("args, needle", [
    (("terrain", "show", "{dem}", "--window", "1e308", "--no-png"), "--window must be > 0 m"),
    (("terrain", "show", "{dem}", "--window", "nan", "--no-png"), "--window must be > 0 m"),
    (("assess", "{dem}", "--x", 0, "--y", 0, "--yaw", "1e308"), "[-360, 360] degrees"),
    (("render", "{dem}", "--x", 0, "--y", 0, "--width", 0, "-o", "{tmp}/r.png"), "--width must be"),
    (("predict", "{dem}", "--model", "{tmp}/m.json", "--x", "nan", "--y", 0), "--x"),
])
def test_cli_numbers_out_of_range(capsys, tmp_path, dem, args, needle):
    args = [str(a).replace("{dem}", str(dem)).replace("{tmp}", str(tmp_path)) for a in args]
    code, _, err = run(capsys, *args)
    one_line_error(code, err, needle)
    assert not (tmp_path / "r.png").exists()


# ---------------------------------------------------------------- damaged model.json
@pytest.fixture(scope="module")
def model_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("model")
    assert main(["learn", "-o", str(out), "--samples", "60", "--chunk", "30", "--method", "quasistatic",
                 "--no-figure", "--workers", "1", "--format", "csv"]) == 0
    return json.loads((out / "model.json").read_text())


@pytest.mark.parametrize("damage, needle", [
    (lambda d: d["coef"].__setitem__("G", d["coef"]["G"][:3]), "'coef' of G must hold 18 finite numbers, got 3"),
    (lambda d: d["spread_coef"].__setitem__("O", d["spread_coef"]["O"][:-1]), "'spread_coef' of O must hold 171"),
    (lambda d: d["coef"].pop("A"), "target A has no 'coef'"),
    (lambda d: d["targets"].append("Z"), "unknown target 'Z'"),
    (lambda d: d["scales"].__setitem__("roughness", 0), "'scales' and 'window_half_size' must be"),
    (lambda d: d["trend"]["G"].__setitem__("coef", [1.0]), "the trend of G must hold 4"),
])
def test_a_damaged_model_is_refused(model_json, tmp_path, damage, needle):
    from tracktrav.learn.model import load_model

    data = json.loads(json.dumps(model_json))
    load_model_path = tmp_path / "m.json"
    load_model_path.write_text(json.dumps(data))
    load_model(load_model_path)  # intact: accepted
    damage(data)
    load_model_path.write_text(json.dumps(data))
    with pytest.raises(InputError, match=needle.replace("(", r"\(").replace("'", "'")):
        load_model(load_model_path)


# ---------------------------------------------------------------- names and XML
@pytest.mark.parametrize("name", ['fl"ip', "a<b", "x&y", "", "a b", "é"])
def test_part_names_that_would_break_xml_are_refused(name):
    text = TALOS.replace("name: front_left", f"name: {json.dumps(name)}", 1)
    assert text != TALOS
    with pytest.raises(InputError, match="field 'flippers\\[0\\].name' must be"):
        robot_from_yaml(text)


def test_exports_are_parsed_back(tmp_path):
    from tracktrav.robot.export import check_xml, export_robot

    with pytest.raises(InputError, match="is not well-formed XML"):
        check_xml('<robot name="a"b"/>', "URDF of robot x")
    for fmt in ("mjcf", "urdf"):
        path = export_robot(load_robot("talos"), fmt, tmp_path / f"t.{fmt}.xml")
        check_xml(path.read_text(), fmt)


# ---------------------------------------------------------------- accepted silently
@pytest.mark.parametrize("text", ["1 1 1\n", "1 1 1\n1.01 1.01 1\n1.02 1 1\n"])
def test_a_cloud_inside_one_cell_is_refused(capsys, tmp_path, text):
    (tmp_path / "c.xyz").write_text(text)
    code, _, err = run(capsys, "terrain", "import", tmp_path / "c.xyz", "-o", tmp_path / "d.npz")
    one_line_error(code, err, "2 x 2 cells")
    assert not (tmp_path / "d.npz").exists()


def test_import_resolution_out_of_range(capsys, tmp_path):
    (tmp_path / "c.xyz").write_text("0 0 1\n1 1 0\n2 0 1\n")
    code, _, err = run(capsys, "terrain", "import", tmp_path / "c.xyz", "-r", "1e308", "-o", tmp_path / "d.npz")
    one_line_error(code, err, "resolution must lie in")


# ---------------------------------------------------------------- real terrain that should just work
@pytest.mark.parametrize("tile, resolution", [("full_ramp", 0.025), ("full_ramp", 0.03), ("half_ramp", 0.025)])
def test_nist_tiles_abut_at_their_junctions(data_file, tile, resolution):
    from tracktrav.terrain.io.importer import import_terrain
    from tracktrav.terrain.meshes import JUNCTION_OVERLAP

    # before the fix these tilings had a line of unknown cells along x = 0 (184, 155 and 46 cells)
    layers = import_terrain(data_file(f"nist/{tile}.dae"), resolution, tile=(2, 2))
    t = layers.terrain
    xs, ys = t.xy_grid()
    seam = (np.abs(xs) < resolution) | (np.abs(ys) < resolution)
    assert seam.sum() > 50 and not np.isnan(t.heights[seam]).any()
    # the seam column holds the heights of its neighbours (the ramps are continuous across it)
    j = int(np.argmin(np.abs(xs[0])))
    assert np.nanmax(np.abs(t.heights[:, j] - t.heights[:, j - 1])) < 0.4 * resolution + 1e-9
    assert JUNCTION_OVERLAP <= 0.01 * resolution  # the overlap changes no cell


def test_assessment_at_a_nist_junction_needs_no_max_hole(data_file, capsys, tmp_path):
    out = tmp_path / "arena.npz"
    code, _, err = run(capsys, "terrain", "import", data_file("nist/full_ramp.dae"), "--tile", "3x3",
                       "-r", "0.025", "-o", out)
    assert code == 0, err
    # x = 0.59 m is the junction of the first and second columns of tiles
    code, out_text, err = run(capsys, "assess", out, "--x", 0.59, "--y", 0.0, "--method", "quasistatic", "--json")
    assert code == 0, err
    assert json.loads(out_text)["costs"]["G"] > 0


def test_base_poses_chain_with_the_sensor_calibration(data_file, capsys, tmp_path):
    scan = data_file("monoforce/marv_lidar_scan.npz")
    calib = data_file("monoforce/marv_calibration.yaml")
    common = ["-r", "0.1", "--transform", calib, "--key", "T_base_link__os_sensor", "--crop", "-4,4,-4,4"]
    code, _, err = run(capsys, "terrain", "import", scan, "-o", tmp_path / "base.npz", *common)
    assert code == 0, err
    # a log of the base's poses: at t = 2 s the base stood at (10, -5, 2) m, level, heading +x
    log = tmp_path / "poses.csv"
    log.write_text("stamp,T00,T01,T02,T03,T10,T11,T12,T13,T20,T21,T22,T23\n"
                   "1.0,1,0,0,0,0,1,0,0,0,0,1,0\n"
                   "2.0,1,0,0,10,0,1,0,-5,0,0,1,2\n")
    world = ["-r", "0.1", "--transform", calib, "--key", "T_base_link__os_sensor", "--crop", "6,14,-9,-1"]
    code, _, err = run(capsys, "terrain", "import", scan, "-o", tmp_path / "world.npz", *world,
                       "--poses", log, "--stamp", 2.0)
    assert code == 0, err
    base, moved = Terrain.load(tmp_path / "base.npz"), Terrain.load(tmp_path / "world.npz")
    # world = pose x calibration x p: the base-frame DEM moved by (10, -5, 2) m
    np.testing.assert_allclose(moved.origin, base.origin + [10.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(moved.heights, base.heights + 2.0, atol=1e-6, equal_nan=True)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killing_learn_ends_its_workers_and_frees_the_folder(tmp_path, sig):
    out = tmp_path / "ds"
    env = {**os.environ, "PYTHONPATH": SRC}
    cmd = [sys.executable, "-m", "tracktrav", "learn", "-o", str(out), "--samples", "100000", "--chunk", "4",
           "--method", "physics", "--workers", "2", "--no-figure", "--format", "csv"]
    learn = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while not list((out / "data").glob("chunk-*.csv")) and time.time() < deadline and learn.poll() is None:
            time.sleep(0.2)
        assert learn.poll() is None, learn.stderr.read()
        workers = _children(learn.pid)
        assert len(workers) >= 2 and (out / ".lock").read_text() == str(learn.pid)
        learn.send_signal(sig)
        assert learn.wait(60) == (143 if sig == signal.SIGTERM else -signal.SIGKILL)
        assert _all_end(workers)
        # SIGTERM cleans up; after kill -9 the lock names a dead process and the next run takes it over
        assert (out / ".lock").exists() == (sig == signal.SIGKILL)
        assert not list((out / "data").glob(".chunk-*.tmp")) or sig == signal.SIGKILL
    finally:
        learn.kill()
        learn.wait()
        learn.stderr.close()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_killing_a_physics_map_ends_its_workers(tmp_path, sig):
    dem = tmp_path / "big.npz"
    terrain = generators.rough(6.0, 0.05, roughness=0.03, correlation_length=0.3, rng=0)
    terrain.save(dem)
    # compile the physics path's kernels into the disk cache first: on a fresh clone a worker would
    # otherwise be compiling them (tens of seconds on a loaded machine) when the signal comes
    assess_many(terrain, RobotModel.load("talos"), np.zeros((2, 3)), method="physics", workers=1)
    cmd = [sys.executable, "-m", "tracktrav", "map", str(dem), "--robot", "talos", "--method", "physics",
           "--workers", "2", "--yaws", "8", "-o", str(tmp_path / "m.npz")]
    job = subprocess.Popen(cmd, env={**os.environ, "PYTHONPATH": SRC}, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL)
    try:
        workers = _wait_for_workers(job)
        assert job.poll() is None and len(workers) >= 2
        time.sleep(1.0)  # the workers are busy with states now
        job.send_signal(sig)
        job.wait(60)  # a loaded 2-core CI machine: the pool shuts down after its workers are killed
        assert _all_end(workers)
        assert not (tmp_path / "m.npz").exists()  # no half-written map
    finally:
        job.kill()
        job.wait()


def test_notched_nist_tiles_have_their_junction_seam_closed(data_file):
    from tracktrav.terrain.io.importer import import_terrain
    from tracktrav.terrain.io.meshes import load_mesh
    from tracktrav.terrain.meshes import tile_junctions

    path, r = data_file("nist/elevated_ramps.dae"), 0.02
    vertices, _ = load_mesh(path)  # one half of a side stands 5 mm proud: the tile is 1.185 x 1.18 m
    xs_j, ys_j = tile_junctions(vertices, 3, 3)
    layers = import_terrain(path, r, tile=(3, 3))
    t, filled = layers.terrain, layers.filled
    xs, ys = t.xy_grid()
    near = (np.abs(xs[..., None] - xs_j).min(-1) <= r) | (np.abs(ys[..., None] - ys_j).min(-1) <= r)
    # before: 92 unknown cells along the junctions (and 108 along a float32 seam inside the tiles)
    assert not np.isnan(t.heights[near]).any() and not np.isnan(t.heights).any()
    assert filled.sum() > 50 and near[filled].all() and (layers.counts[filled] == 0).all()
    checked = 0
    for x_j in xs_j:  # a filled cell of a vertical seam lies between the known cells beside the band
        band = np.nonzero(np.abs(xs[0] - x_j) <= r)[0]
        left, right = t.heights[:, band[0] - 1], t.heights[:, band[-1] + 1]
        for i, j in zip(*np.nonzero(filled[:, band])):
            h = t.heights[i, band[j]]
            assert min(left[i], right[i]) - 1e-9 <= h <= max(left[i], right[i]) + 1e-9
            checked += 1
    assert checked > 20


LIBRARY_BATCH = """
import numpy as np
from tracktrav import RobotModel, assess_many
from tracktrav.terrain import generators
terrain = generators.rough(6.0, 0.05, roughness=0.03, correlation_length=0.3, rng=0)
rng = np.random.default_rng(0)
states = np.column_stack([rng.uniform(-2, 2, 4000), rng.uniform(-2, 2, 4000), rng.uniform(-3, 3, 4000)])
assess_many(terrain, RobotModel.load("talos"), states, method="physics", workers=2)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc")
def test_a_library_batch_s_workers_die_with_their_parent():
    """Not only the CLI: a program of its own calling assess_many loses its pool when killed."""
    job = subprocess.Popen([sys.executable, "-c", LIBRARY_BATCH], env={**os.environ, "PYTHONPATH": SRC},
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        workers = _wait_for_workers(job)
        assert job.poll() is None and len(workers) >= 2
        time.sleep(1.0)
        job.kill()
        job.wait(60)  # a loaded 2-core CI machine: the pool shuts down after its workers are killed
        assert _all_end(workers)
    finally:
        job.kill()
        job.wait()


def test_a_robot_leaving_the_patch_stops_algorithm_1_at_once():
    """The step loop ends as soon as the chassis is off the simulated patch, not at the step cap."""
    unstable = AssessOptions()
    object.__setattr__(unstable, "timestep", 1.0)  # a divergence that throws the robot off at once
    a = assess(generators.plane(4.0, 0.05), load_robot("talos"), 0.0, 0.0, 0.0, method="physics", options=unstable)
    assert a.status == "left_terrain" and "fell through the terrain" in a.reason
    assert a.steps < 20 < unstable.max_steps
