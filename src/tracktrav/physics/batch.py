"""The physics stabiliser's side of the one contract: `stable_states` over N prescribed states.

Each state runs `tracktrav.physics.state.stable_state` (Algorithms 1 and 2); the states are split
into chunks over a process pool whose workers die with this process. A state that fails (off the
map, a diverged simulation) becomes an invalid row with its reason, so a batch never stops for one
state; with ``strict=True`` (a single assessment) its error is raised instead.
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from .._checks import check_states, usable_states
from .._procs import die_with_parent
from ..errors import InputError, TracktravError
from ..options import AssessOptions, check_options
from ..progress import ProgressBar
from ..result import StableStates
from ..robot.model import RobotModel, check_robot
from ..terrain.dem import Terrain, check_terrain
from .state import stable_state

METHOD = "physics"
#: the stage timings (ms) of every physics row
STAGES = ("stabilize", "articulate")
REASON_NOT_FINITE = "state is not finite (x, y, yaw must be numbers, |yaw| at most 1e6 rad)"

#: (terrain, robot, options) of the batch a pool worker serves, set once by `_init_worker`
_worker_batch: tuple | None = None


def _init_worker(parent_pid: int, terrain: Terrain, robot: RobotModel, options: AssessOptions) -> None:
    """Pool initializer: die with the parent, and keep the batch's inputs (handed over once per
    worker, not pickled again with every chunk of states)."""
    global _worker_batch
    die_with_parent(parent_pid)
    _worker_batch = (terrain, robot, options)


def _chunk(args):
    """Pool worker: `_rows` of a chunk (states, indices) of the batch `_init_worker` set."""
    terrain, robot, options = _worker_batch
    return _rows(terrain, robot, options, *args)


def _rows(terrain, robot, options, states, indices, strict=False):
    """Stable states of a chunk; a state that fails comes back as (index, reason)."""
    out = []
    for i, (x, y, yaw) in zip(indices, states):
        try:
            out.append((i, stable_state(terrain, robot, float(x), float(y), float(yaw), options)))
        except Exception as exc:  # noqa: BLE001 - one state's failure (e.g. OverflowError) must not end the batch
            if strict:
                raise
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            out.append((i, reason if isinstance(exc, TracktravError) else f"{type(exc).__name__}: {reason}"[:300]))
    return out


def stable_states(terrain: Terrain, robot: RobotModel, states, options: AssessOptions | dict | None = None, *,
                  workers: int | None = None, progress: bool = False, keep_contacts: bool = True,
                  strict: bool = False) -> StableStates:
    """Physics stable states of (N, 3) states (x, y metres, yaw radians).

    Parameters
    ----------
    terrain, robot : Terrain, RobotModel. options : AssessOptions or a dict of its fields.
    workers : processes (default: all cores; 1 = in this process).
    progress : show a progress bar.
    keep_contacts : accepted for the common contract; physics rows always keep their contacts.
    strict : raise a state's error instead of making it an invalid row.

    Returns
    -------
    StableStates with ``underside``, ``vicinity``, ``speed_history`` and ``stages`` per row and
    ``timings`` of `STAGES` (ms); no fused costs.
    """
    check_terrain(terrain)
    check_robot(robot)
    options = check_options(options)
    states = check_states(states)
    rows: list = [""] * len(states)
    finite = usable_states(states)
    for i in np.nonzero(~finite)[0]:
        if strict:
            raise InputError(REASON_NOT_FINITE)
        rows[i] = REASON_NOT_FINITE
    todo = np.nonzero(finite)[0]
    workers = (os.cpu_count() or 1) if workers is None else max(1, int(workers))
    chunk = max(1, min(64, len(todo) // (4 * workers) or 1))
    jobs = [(states[todo[k:k + chunk]], todo[k:k + chunk]) for k in range(0, len(todo), chunk)]
    with ProgressBar(len(todo), "assess (physics)", progress) as bar:
        if workers == 1 or len(jobs) <= 1:
            _collect(rows, (_rows(terrain, robot, options, *job, strict=strict) for job in jobs), bar)
        else:
            # the workers die with this process, however it ends (library callers too, not only the CLI)
            pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker,
                                       initargs=(os.getpid(), terrain, robot, options))
            try:
                _collect(rows, pool.map(_chunk, jobs), bar)
            except BaseException:
                # interrupted (SIGTERM, Ctrl-C) or failed: leave without joining the pool, whose
                # workers may be dead already; a joining shutdown can wait forever on its feeder thread
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            pool.shutdown()
    return StableStates.from_rows(METHOD, states, rows, len(robot.bogie_tracks), robot.n_flippers, STAGES)


def _collect(rows: list, results, bar) -> None:
    for chunk in results:
        for i, result in chunk:
            rows[i] = result
        bar.update(len(chunk))
