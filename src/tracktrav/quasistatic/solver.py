"""Public entry points of the quasi-static stabiliser: `assess_one` and `assess_batch`.

Both run the same compiled kernel (`tracktrav.quasistatic.kernel`), so a batch row equals the
single answer for that state bit for bit (for the same sampling).
"""

from __future__ import annotations

import time

import numpy as np

from .._checks import check_finite_float, check_states
from ..costs.orientation import check_weights
from ..errors import InputError
from ..options import AssessOptions
from ..result import Assessment, BatchAssessment
from ..robot.model import RobotModel
from ..terrain.dem import Terrain
from . import kernel as K
from .samples import FINENESS, solver_arrays
from ..costs.stability import angle_stability

METHOD = "quasistatic"
#: Levenberg-Marquardt iteration cap of the pose solve (past it: converged = False).
MAX_ITER = 200
#: underside spacing (m) of G with ``sampling="coarse"`` (G's cost grows fast with its samples; the
#: difference to the 0.02 m default is checked in tests/test_quasistatic_solver.py).
COARSE_CLEARANCE_SPACING = 0.04
#: contacts kept per state by `assess_batch` (support-polygon vertices; more are truncated).
BATCH_MAX_CONTACTS = 64


_TABLES: dict = {}


def _terrain_tables(terrain: Terrain):
    """`kernel.terrain_tables` of a terrain, cached while the same heights array is in use."""
    key = id(terrain.heights)
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is terrain.heights:
        return hit[1]
    sat, blocks = K.terrain_tables(terrain.heights)
    tables = (sat, blocks / terrain.resolution)
    if len(_TABLES) > 8:
        _TABLES.clear()
    _TABLES[key] = (terrain.heights, tables)
    return tables


def _check_inputs(terrain, robot, options):
    if not isinstance(terrain, Terrain):
        raise InputError(f"terrain must be a tracktrav Terrain, got {type(terrain).__name__}")
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a tracktrav RobotModel, got {type(robot).__name__}")
    if options is None:
        options = AssessOptions()
    if not isinstance(options, AssessOptions):
        raise InputError(f"options must be a tracktrav AssessOptions or None, got {type(options).__name__}")
    return options


def _check_sampling(sampling: str) -> str:
    if sampling not in FINENESS:
        raise InputError(f"sampling must be one of {', '.join(sorted(FINENESS))}, got {sampling!r}")
    return sampling


def _clearance_spacing(options, sampling: str) -> float:
    """Underside sample spacing of G: the option's, at least `COARSE_CLEARANCE_SPACING` when coarse."""
    if sampling == "coarse":
        return max(float(options.clearance_spacing), COARSE_CLEARANCE_SPACING)
    return float(options.clearance_spacing)


def _run(terrain, robot, states, options, sampling, hull_only, kmax):
    arrays = solver_arrays(robot, sampling, _clearance_spacing(options, sampling))
    weights = np.asarray(check_weights(options.weights if options.weights is not None else robot.cost_weights))
    tol = options.flipper_tolerance
    flip_tol = -1.0 if tol is None else float(tol)
    n, nb, nf = len(states), len(robot.bogie_tracks), robot.n_flippers
    out = dict(
        out_f=np.full((n, K.N_FLOAT), np.nan), out_bogie=np.full((n, nb), np.nan),
        out_flip=np.full((n, nf), np.nan), out_flag=np.zeros((n, nf), np.int8),
        contacts=np.zeros((n, kmax, 3)), n_contacts=np.zeros(n, np.int64), codes=np.zeros(n, np.int64),
        iters=np.zeros(n, np.int64), conv=np.zeros(n, np.bool_))
    sat, blocks = _terrain_tables(terrain)
    K.solve_batch(np.ascontiguousarray(states, dtype=np.float64), terrain.heights, sat, blocks, K.SLOPE_BLOCK,
                  float(terrain.origin[0]), float(terrain.origin[1]), float(terrain.resolution), float(robot.reach),
                  *arrays.kernel_args(), weights, flip_tol, MAX_ITER, hull_only, *out.values())
    return out, arrays


def assess_one(terrain: Terrain, robot: RobotModel, x: float, y: float, yaw: float,
               options: AssessOptions | None = None, *, sampling: str = "fine") -> Assessment:
    """The quasi-static stable state of ``robot`` at (x, y, yaw) on ``terrain`` and its costs.

    Parameters
    ----------
    terrain : Terrain
    robot : RobotModel
    x, y : float, metres; yaw : float, radians. The prescribed state s_path.
    options : AssessOptions, optional
        Reads ``flipper_tolerance`` (bisection of each flipper's contact angle), ``clearance_spacing``
        (underside samples of G) and ``weights`` (of O). The physics fields do not apply.
    sampling : ``"fine"`` (default) or ``"coarse"``: spacing of the contact samples (see
        `tracktrav.quasistatic.samples.FINENESS`); coarse also spaces G's underside samples at
        least `COARSE_CLEARANCE_SPACING` apart.

    Returns
    -------
    Assessment with ``method="quasistatic"``, ``drift_modelled=False`` and zero drift; ``steps`` are
    the pose solver's iterations and ``converged`` whether it met its step tolerance.

    Raises
    ------
    InputError
        For a bad argument, or a state whose footprint is off the map or on unknown cells (the
        batch marks those invalid instead).
    """
    options = _check_inputs(terrain, robot, options)
    sampling = _check_sampling(sampling)
    x, y, yaw = (check_finite_float(v, name) for v, name in ((x, "x"), (y, "y"), (yaw, "yaw")))
    t0 = time.perf_counter()
    arrays = solver_arrays(robot, sampling, _clearance_spacing(options, sampling))
    kmax = len(arrays.pv) + len(arrays.fpts)
    out, arrays = _run(terrain, robot, np.array([[x, y, yaw]]), options, sampling, False, kmax)
    ms = (time.perf_counter() - t0) * 1e3
    code = int(out["codes"][0])
    if code != K.OK:
        raise InputError(f"state (x={x:.3f}, y={y:.3f}, yaw={np.degrees(yaw):.1f} deg) cannot be assessed: "
                         f"{K.REASONS[code]}")
    f = out["out_f"][0]
    contacts = out["contacts"][0, :out["n_contacts"][0]].copy()
    com = f[K.COM_X:K.COM_Z + 1].copy()
    stab = angle_stability(contacts, com) if len(contacts) else None
    polygon = stab.polygon if stab is not None else np.zeros((0, 3))
    angles = stab.angles if stab is not None else np.zeros(0)
    flags = out["out_flag"][0]
    return Assessment(
        method=METHOD, x=x, y=y, z=float(f[K.Z]), roll=float(f[K.ROLL]), pitch=float(f[K.PITCH]), yaw=yaw,
        x_path=x, y_path=y, yaw_path=yaw, dx=0.0, dy=0.0, dyaw=0.0,
        bogie_angles=out["out_bogie"][0].copy(), flipper_names=tuple(fl.name for fl in robot.flippers),
        flipper_angles=out["out_flip"][0].copy(), flipper_in_contact=(flags == 1),
        flipper_at_limit=(flags == 2), contacts=contacts, support_polygon=polygon, tipover_angles=angles,
        com=com, G=float(f[K.G_COST]), O=float(f[K.O_COST]), A=float(f[K.A_COST]),
        converged=bool(out["conv"][0]), steps=int(out["iters"][0]), drift_modelled=False,
        timings={"total": ms})


def assess_batch(terrain: Terrain, robot: RobotModel, states, options: AssessOptions | None = None, *,
                 sampling: str = "coarse", keep_contacts: bool = True) -> BatchAssessment:
    """Quasi-static assessments of many states in one compiled, parallel pass.

    Parameters
    ----------
    terrain : Terrain
    robot : RobotModel
    states : array_like of shape (N, 3): (x, y, yaw) rows, metres and radians.
    options : AssessOptions, optional (see `assess_one`).
    sampling : ``"coarse"`` (default: the batch mode, about 2.5 x fewer contact samples and G's
        underside samples at least `COARSE_CLEARANCE_SPACING` apart) or ``"fine"`` (as `assess_one`).
    keep_contacts : when True, ``contacts[i]`` holds state i's support-polygon contact points
        (the 2D convex hull of its contacts seen from above, counter-clockwise, at most
        `BATCH_MAX_CONTACTS`); when False every entry is empty (faster for large maps).

    Returns
    -------
    BatchAssessment with ``method="quasistatic"``; rows whose footprint is off the map, on unknown
    cells, or whose state is not finite have ``valid=False``, NaN values and a ``reason``. The
    batch itself never fails for a bad state. ``timings["total"]`` is the batch's wall time per
    state, milliseconds.
    """
    options = _check_inputs(terrain, robot, options)
    sampling = _check_sampling(sampling)
    states = check_states(states)
    t0 = time.perf_counter()
    kmax = BATCH_MAX_CONTACTS if keep_contacts else 1
    out, _ = _run(terrain, robot, states, options, sampling, True, kmax)
    n = len(states)
    batch = BatchAssessment.empty(METHOD, states, tuple(f.name for f in robot.flippers),
                                  len(robot.bogie_tracks), drift_modelled=False)
    codes = out["codes"]
    valid = codes == K.OK
    f = out["out_f"]
    nan = np.where(valid, 0.0, np.nan)
    batch.x[:] = states[:, 0] + nan
    batch.y[:] = states[:, 1] + nan
    batch.yaw[:] = states[:, 2] + nan
    for name, col in (("z", K.Z), ("roll", K.ROLL), ("pitch", K.PITCH), ("G", K.G_COST), ("O", K.O_COST),
                      ("A", K.A_COST)):
        getattr(batch, name)[:] = f[:, col] + nan
    for name in ("dx", "dy", "dyaw"):
        getattr(batch, name)[:] = nan
    batch.com[:] = f[:, K.COM_X:K.COM_Z + 1] + nan[:, None]
    batch.bogie_angles[:] = out["out_bogie"] + nan[:, None]
    batch.flipper_angles[:] = out["out_flip"] + nan[:, None]
    batch.flipper_in_contact[:] = (out["out_flag"] == 1) & valid[:, None]
    batch.flipper_at_limit[:] = (out["out_flag"] == 2) & valid[:, None]
    batch.converged[:] = out["conv"] & valid
    batch.steps[:] = out["iters"]
    batch.valid[:] = valid
    batch.reason = [K.REASONS[int(c)] for c in codes]
    if keep_contacts:
        buf, nc = out["contacts"], out["n_contacts"]
        batch.contacts = [buf[i, :nc[i]] for i in range(n)]
    ms = (time.perf_counter() - t0) * 1e3
    batch.timings = {"total": np.full(n, ms / max(n, 1))}
    return batch
