"""Shared fixtures and domain asserts."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

TEST_DATA = Path(__file__).resolve().parent / "data"
SHARED_DATA = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data").resolve()


def real_file(relative: str) -> Path:
    """A real data file by its path under a data folder: ``tests/data`` first, then ``../shared/data``.

    The small files live in ``tests/data`` (so a fresh clone runs their tests); files too large to
    keep in the repository are only in ``../shared/data``, and their tests skip where the checkout
    has no ``shared/`` beside it.
    """
    for root in (TEST_DATA, SHARED_DATA):
        path = root / relative
        if path.exists():
            return path
    pytest.skip(f"real data file {relative} is in neither tests/data nor the shared data at {SHARED_DATA}")


@pytest.fixture
def data_file():
    """``real_file`` as a fixture: ``data_file("nist/stepfield.dae")`` -> Path (skips when neither folder has it)."""
    return real_file


def assert_angle_close(actual_rad, expected_rad, tol_deg, what="angle"):
    """Angles in radians agree within ``tol_deg`` degrees."""
    diff = np.degrees(np.asarray(actual_rad) - np.asarray(expected_rad))
    assert np.all(np.abs(diff) <= tol_deg), f"{what}: {np.degrees(actual_rad)} deg vs {np.degrees(expected_rad)} deg"


def normal_at(terrain, x, y) -> np.ndarray:
    """Upward unit normal of the DEM's triangulated surface at world (x, y), shape ``x.shape + (3,)``
    (NaN where unknown): (-dz/dx, -dz/dy, 1) normalised, from `Terrain.gradient_at`."""
    gx, gy = terrain.gradient_at(x, y)
    n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def reason_at(costmap, k: int, r: int, c: int) -> str:
    """Why state (yaw k, row r, column c) of a `CostMap` is invalid ("" if valid)."""
    return costmap.reasons[int(costmap.reason_code[k, r, c])]


class BackgroundJob:
    """A subprocess whose output a test reads later: `run_limited`'s limits, output in files (a pipe
    could fill and block it), and a scratch folder (``folder``) removed with it; ``folder_env`` names
    an environment variable that is set to a subfolder of it (for example a numba cache of its own)."""

    def __init__(self, cmd, cpu_seconds: float, env=None, input: str | None = None, folder_env: str | None = None):
        import resource

        limit = int(cpu_seconds)

        def limits():
            resource.setrlimit(resource.RLIMIT_CPU, (limit, limit))

        self.folder = Path(tempfile.mkdtemp(prefix="tracktrav-job-"))
        if folder_env is not None:
            env = dict(env if env is not None else os.environ, **{folder_env: str(self.folder / folder_env.lower())})
        self.timeout = 15 * limit
        self._out = open(self.folder / "stdout", "w+")
        self._err = open(self.folder / "stderr", "w+")
        self.proc = subprocess.Popen(cmd, preexec_fn=limits, env=env, stdin=subprocess.PIPE, stdout=self._out,
                                     stderr=self._err, text=True)
        self.proc.stdin.write(input or "")
        self.proc.stdin.close()

    def result(self) -> subprocess.CompletedProcess:
        """Wait for it (the wall-clock timeout, 15 times the CPU limit, only ends a blocked process)."""
        try:
            self.proc.wait(timeout=self.timeout)
        finally:
            self.close()
        return subprocess.CompletedProcess(self.proc.args, self.proc.returncode, self._stdout, self._stderr)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for f in (self._out, self._err):
            if not f.closed:
                f.seek(0)
                setattr(self, "_stdout" if f is self._out else "_stderr", f.read())
                f.close()
        shutil.rmtree(self.folder, ignore_errors=True)


#: jobs started when collection finishes, by test node id (see `pytest_collection_finish`)
_JOBS: dict[str, BackgroundJob] = {}


def pytest_collection_finish(session):
    """Start the background jobs of the tests selected to run: a test module's ``BACKGROUND`` maps a
    test's name to a function of no arguments that returns its `BackgroundJob`. A long subprocess
    (a fresh numba compilation, over a minute) then runs on the second core while the suite goes on,
    and its test only waits for what is left of it."""
    for item in session.items:
        make = getattr(item.module, "BACKGROUND", {}).get(getattr(item, "originalname", item.name))
        if make is not None and item.nodeid not in _JOBS:
            _JOBS[item.nodeid] = make()


def pytest_sessionfinish(session):
    for job in _JOBS.values():  # the tests that did not run (-x, a keyboard interrupt)
        job.close()
    _JOBS.clear()


@pytest.fixture
def background_job(request) -> BackgroundJob:
    """This test's job from its module's ``BACKGROUND``, started at collection (or now)."""
    job = _JOBS.pop(request.node.nodeid, None)
    return job if job is not None else request.module.BACKGROUND[request.node.originalname]()


def run_limited(cmd, cpu_seconds: float, **kwargs):
    """`subprocess.run` of ``cmd`` with a limit on its CPU time (RLIMIT_CPU), not on the wall clock:
    CPU time is the work done, whatever the load (a loaded 2-core machine stretches the wall time
    several times). The wall-clock timeout, 15 times the CPU limit, only ends a blocked process."""
    import resource
    import subprocess

    limit = int(cpu_seconds)

    def limits():
        resource.setrlimit(resource.RLIMIT_CPU, (limit, limit))

    return subprocess.run(cmd, preexec_fn=limits, timeout=15 * limit, **kwargs)
