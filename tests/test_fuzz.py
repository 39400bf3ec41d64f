"""The fuzz suite of issue 15: every bad input of `_fuzz_cases` ends in one line, exit status 2,
within the time limit and the memory limit, leaving no file behind.

Most cases run in this process (the CLI's `main` with captured streams, SIGALRM and RLIMIT_AS
limits); the few in `SUBPROCESS_CASES` run as ``python -m tracktrav`` with RLIMIT_AS and
RLIMIT_CPU, so a runaway there cannot take the test run with it.
"""

from __future__ import annotations

import sys

import pytest

import _fuzz_cases as fuzz

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="SIGALRM, RLIMIT_AS and /proc")

CASES = fuzz.cases()
IN_PROCESS = [(cid, argv) for cid, argv in CASES if cid not in fuzz.SUBPROCESS_CASES]
SUBPROCESS = [(cid, argv) for cid, argv in CASES if cid in fuzz.SUBPROCESS_CASES]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    return fuzz.make_inputs(tmp_path_factory.mktemp("fuzz") / "in")


def test_the_catalogue_covers_every_command():
    from tracktrav.cli import app

    commands = {c.name for c in app.registered_commands} | {g.name for g in app.registered_groups}
    assert len(CASES) >= 200 and len(SUBPROCESS) == len(fuzz.SUBPROCESS_CASES)
    assert commands <= {argv[0] for _, argv in CASES}


def _explain(r) -> str:
    return f"{r.case}: {r.outcome}, status {r.status}, {r.seconds:.1f} s, left {r.left}\n{r.stderr[-2000:]}"


@pytest.mark.parametrize("cid, argv", IN_PROCESS, ids=[c for c, _ in IN_PROCESS])
def test_bad_input_in_process(inputs, tmp_path, cid, argv):
    r = fuzz.run_case(cid, argv, inputs, tmp_path / "out")
    assert r.outcome == "ok", _explain(r)


@pytest.mark.parametrize("cid, argv", SUBPROCESS, ids=[c for c, _ in SUBPROCESS])
def test_bad_input_in_a_limited_process(inputs, tmp_path, cid, argv):
    r = fuzz.run_subprocess_case(cid, argv, inputs, tmp_path / "out")
    assert r.outcome == "ok", _explain(r)
