"""Finite-difference checks of the analytic derivatives the quasi-static solver uses: the rows of
`_gaps.sample_rows` (from `_gaps.sample_gaps`) and `_gaps.vertex_gaps` (d gap / d theta),
and the gradient of `_energy.potential` (Algorithm 2's first contact is closed-form, no derivative:
`tests/test_quasistatic_geometry.py`).

The terrain is smooth (a tilted plane plus a gentle sinusoid), so the triangulated surface is
linear inside each triangle; a central difference whose two one-sided halves disagree has
crossed a triangle edge (a kink) and is left out, and the test asks that almost none are.
"""

from __future__ import annotations

import inspect
from dataclasses import replace

import numpy as np
import pytest

from tracktrav.quasistatic import _energy, _gaps, _kinematics
from tracktrav.quasistatic._kernel import new_workspace
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.model import RobotModel
from tracktrav.terrain.surface import grid_from_heights

H = 1e-6  # finite-difference step, rad or m


def call(fn, **named):
    """Call a numba kernel with the arguments its signature names, taken from ``named``."""
    params = inspect.signature(fn.py_func).parameters
    missing = [p for p in params if p not in named]
    assert not missing, f"{fn.__name__} wants {missing}: update the test's argument table"
    return fn(*(named[p] for p in params))


@pytest.fixture(scope="module")
def smooth_grid():
    res = 0.05
    n = 121
    xs = -3.0 + res * np.arange(n)
    X, Y = np.meshgrid(xs, xs)
    heights = 0.12 * X - 0.07 * Y + 0.03 * np.sin(2 * np.pi * X / 1.3) * np.cos(2 * np.pi * Y / 1.7)
    return grid_from_heights(heights, (xs[0], xs[0]), res)


def talos_variants():
    talos = RobotModel.load("talos")
    # independent bogies with springs: two bogie variables and the spring term of U
    tracks = tuple(replace(t, bogie=replace(t.bogie, stiffness=25.0)) if t.bogie is not None else t
                   for t in talos.tracks)
    free = replace(talos, name="talos_free_bogies", bogie_differential=False, tracks=tracks)
    return {"talos": talos, "talos_free_bogies": free}


ROBOTS = talos_variants()


def setup(robot, theta_tail, grid, yaw=0.4, x=0.13, y=-0.21, z=0.35, roll=0.06, pitch=-0.09):
    compiled = compile_robot(robot)
    a = compiled.arrays
    ns = a.coupling.shape[1]
    theta = np.array([z, roll, pitch, *theta_tail[:ns]], dtype=float)
    ws = new_workspace(a, 4096)
    frame = (ws.R, ws.dRr, ws.dRp, ws.T, ws.cq, ws.sq)
    return a, ws, frame, theta, (x, y, yaw)


def at(theta, a, frame, xyy):
    x, y, yaw = xyy
    call(_kinematics.set_frame, theta=theta, x=x, y=y, yaw=yaw, coupling=a.coupling, frame=frame)


def at_steps(theta, k, a, frame, xyy, evaluate):
    """``evaluate()`` with theta[k] moved by +H, 0 and -H (the pose set in ``frame`` each time)."""
    values = []
    for d in (H, 0.0, -H):
        t = theta.copy()
        t[k] += d
        at(t, a, frame, xyy)
        values.append(evaluate())
    return values


def kink_free_central(f_plus, f_zero, f_minus, h):
    """Central difference and whether the two one-sided differences agree (no kink crossed)."""
    central = (f_plus - f_minus) / (2 * h)
    fwd, bwd = (f_plus - f_zero) / h, (f_zero - f_minus) / h
    return central, np.abs(fwd - bwd) < 1e-5


def sample_gaps_all(a, ws, frame, grid, want, tau=np.inf):
    """Every sample's gap (`sample_gaps`) and, when ``want``, its rows (`sample_rows`)."""
    P = a.pts.shape[0]
    gaps = np.full(P, np.nan)
    slopes = np.full((P, 2), np.nan)
    A = np.zeros((P, a.coupling.shape[1] + 3))
    b = np.zeros(P)
    row_id = np.full(P, -1, np.int64)
    idx = np.zeros(1, np.int64)
    low = call(_gaps.sample_gaps, robot=a, grid=grid, frame=frame, idx=idx, count=-1, gaps=gaps, slopes=slopes)
    m = 0
    if want:
        m = call(_gaps.sample_rows, robot=a, frame=frame, idx=idx, count=-1, gaps=gaps, slopes=slopes, tau=tau,
                 rows=(A, b, row_id))
    return low, m, gaps, A, b, row_id


@pytest.mark.parametrize("name", list(ROBOTS))
def test_sample_gap_rows_match_finite_differences(name, smooth_grid):
    a, ws, frame, theta, xyy = setup(ROBOTS[name], [0.11, -0.07], smooth_grid)
    at(theta, a, frame, xyy)
    low, m, gaps, A, b, row_id = sample_gaps_all(a, ws, frame, smooth_grid, True)
    P = a.pts.shape[0]
    assert np.isfinite(low) and m == P  # tau = inf: a row per sample, every sample on the map
    assert low == pytest.approx(np.min(gaps))
    rows = row_id[:m]
    assert sorted(rows.tolist()) == list(range(P))
    np.testing.assert_allclose(b[:m], -gaps[rows], atol=0)
    checked = 0
    for k in range(len(theta)):
        gs = at_steps(theta, k, a, frame, xyy, lambda: sample_gaps_all(a, ws, frame, smooth_grid, False)[2])
        fd, ok = kink_free_central(*gs, H)
        fd, ok = fd[rows], ok[rows]
        assert ok.mean() > 0.97, f"theta[{k}]: {np.sum(~ok)} of {len(ok)} differences cross an edge"
        np.testing.assert_allclose(A[:m, k][ok], fd[ok], atol=2e-7, err_msg=f"{name}: d gap / d theta[{k}]")
        checked += ok.sum()
        if k >= 3:  # a bogie variable moves only its bogie's samples
            assert np.abs(fd[ok]).max() > 0.05
    assert checked > 0.97 * len(theta) * P


def vertices_under(a, ws, frame, grid, theta, xyy):
    """Terrain vertices gathered for the primitives at a pose just above the ground (a few cm)."""
    at(theta, a, frame, xyy)
    vbuf = np.zeros((4096, 4))
    nv = call(_gaps.gather_vertices, robot=a, grid=grid, R=ws.R, T=ws.T, radius=a.base_radius, vbuf=vbuf)
    assert 0 < nv < len(vbuf)
    return vbuf[:nv].copy()


def vertex_gaps_all(a, frame, vbuf, want_rows=True, tau=np.inf):
    K = len(vbuf)
    vgaps = np.full(K, np.nan)
    A = np.zeros((K + 1, a.coupling.shape[1] + 3))
    b = np.zeros(K + 1)
    row_id = np.full(K + 1, -1, np.int64)
    m, shift = call(_gaps.vertex_gaps, robot=a, frame=frame, vbuf=vbuf, idx=np.zeros(1, np.int64), count=-1,
                    rows=(A, b, row_id), vgaps=vgaps, tau=tau, id_base=0)
    return m, shift, vgaps, A, b, row_id


@pytest.mark.parametrize("name", list(ROBOTS))
def test_vertex_gap_rows_match_finite_differences(name, smooth_grid):
    robot = ROBOTS[name]
    a, ws, frame, theta, xyy = setup(robot, [0.09, -0.12], smooth_grid)
    # lower the base until its lowest sample is 2 cm above the terrain, so vertices lie close under it
    at(theta, a, frame, xyy)
    low = sample_gaps_all(a, ws, frame, smooth_grid, False)[0]
    theta[0] -= low - 0.02
    vbuf = vertices_under(a, ws, frame, smooth_grid, theta, xyy)
    at(theta, a, frame, xyy)
    m, shift, vgaps, A, b, row_id = vertex_gaps_all(a, frame, vbuf)
    applicable = np.isfinite(vgaps)
    assert m == applicable.sum() and m > 50
    rows = row_id[:m]
    assert np.all(applicable[rows])
    np.testing.assert_allclose(b[:m], -vgaps[rows], atol=0)
    kinds = a.prim_kind[vbuf[rows, 3].astype(int)]
    assert (kinds == 0).any() and (kinds == 1).any()  # the chassis bottom and the track stadiums
    for k in range(len(theta)):
        gs = at_steps(theta, k, a, frame, xyy, lambda: vertex_gaps_all(a, frame, vbuf)[2])
        with np.errstate(invalid="ignore"):
            fd, ok = kink_free_central(*gs, H)
        fd, ok = fd[rows], ok[rows] & np.isfinite(fd[rows])
        assert ok.mean() > 0.97, f"theta[{k}]: {np.sum(~ok)} of {len(ok)} left out"
        np.testing.assert_allclose(A[:m, k][ok], fd[ok], atol=2e-7, err_msg=f"{name}: d vgap / d theta[{k}]")
    # the z shift that makes the lowest vertex touch: min gap / (d gap / dz) over rows with d/dz > 0
    dz = A[:m, 0]
    up = dz > 1e-6
    assert shift == pytest.approx(np.min(vgaps[rows][up] / dz[up]), rel=1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_potential_gradient_matches_finite_differences(name, smooth_grid):
    a, ws, frame, theta, xyy = setup(ROBOTS[name], [0.15, -0.05], smooth_grid, roll=0.3, pitch=-0.4)
    grad = np.zeros(len(theta))

    def U(t, g):
        at(t, a, frame, xyy)
        return call(_energy.potential, robot=a, theta=t, R=ws.R, dRr=ws.dRr, dRp=ws.dRp, cq=ws.cq, sq=ws.sq,
                    grad=g, pb=np.zeros(3))

    U(theta, grad)
    scratch = np.zeros(len(theta))
    fd = np.empty(len(theta))
    for k in range(len(theta)):
        tp, tm = theta.copy(), theta.copy()
        tp[k] += H
        tm[k] -= H
        fd[k] = (U(tp, scratch) - U(tm, scratch)) / (2 * H)
    np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6)
    # dU/dz is the whole robot's weight
    assert grad[0] == pytest.approx(a.mass.sum() * _energy.GRAVITY, rel=1e-12)


def test_potential_value_is_the_weight_times_the_com_height(smooth_grid):
    """Cross-check U against the robot's own kinematics (`body_poses`): sum m_b g z_b + springs."""
    from tracktrav.robot.geometry import body_poses
    from tracktrav.transforms import matrix_from_rpy

    robot = ROBOTS["talos_free_bogies"]
    a, ws, frame, theta, (x, y, yaw) = setup(robot, [0.15, -0.05], smooth_grid, roll=0.2, pitch=-0.3)
    at(theta, a, frame, (x, y, yaw))
    U = call(_energy.potential, robot=a, theta=theta, R=ws.R, dRr=ws.dRr, dRp=ws.dRp, cq=ws.cq, sq=ws.sq,
             grad=np.zeros(len(theta)), pb=np.zeros(3))
    q = a.coupling @ theta[3:]
    poses = body_poses(robot, q)
    R = matrix_from_rpy(theta[1], theta[2], yaw)
    z = 0.0
    c = robot.chassis
    z += c.mass * (R @ np.asarray(c.com))[2]
    for t in robot.tracks:
        if t.bogie is None:
            z += t.mass * (R @ np.asarray(t.center))[2]
        else:
            Rb, pb = poses[t.name]
            z += t.mass * (R @ (Rb @ (np.asarray(t.center) - np.asarray(t.bogie.pivot)) + pb))[2]
    for f in robot.flippers:
        Rb, pb = poses[f.name]
        z += f.mass * (R @ (Rb @ np.array([f.length / 2, 0.0, 0.0]) + pb))[2]
    expected = _energy.GRAVITY * (z + robot.total_mass * theta[0])
    expected += sum(0.5 * t.bogie.stiffness * qb ** 2 for t, qb in zip(robot.bogie_tracks, q))
    assert U == pytest.approx(expected, rel=1e-12, abs=1e-9)
