"""Quasi-static geometry against independent judges.

(a) Flipper first contact against MuJoCo's own collision of the same hull: the robot is put in
    the quasi-static rest pose in the physics scene (patch, scene, `reset_robot`); swept from its
    start angle to its final angle in 1e-3 rad steps, no flipper may penetrate the height field
    raised by the grazing rule's distance beyond MuJoCo's own precision, and each flipper in
    contact must touch at its final angle, on stairs, a step, a rough patch and the NIST
    stepfield; a knife-edge ridge crossing the hull between the DEM's vertices has the analytic
    first contact.
(b) A robot with six independent bogies assesses under NUMBA_BOUNDSCHECK=1 (fresh compilation in
    a subprocess): finite poses, and on a plane the analytic pitch.
(c) On the 3 x 3 NIST stepfield, no DEM vertex lies inside the chassis box or a track stadium at
    the rest pose (distances computed here from `collision_primitives` and `body_poses`).
"""

from __future__ import annotations

import json
import os
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import BackgroundJob
from _flipper_oracle import flipper_penetration
from tracktrav.options import AssessOptions
from tracktrav.physics.scene import extract_patch, get_scene
from tracktrav.physics.settle import reset_robot
from tracktrav.quasistatic import _kernel as K
from tracktrav.geometry.flippers import CONTACT, GRAZE, first_contact
from tracktrav.quasistatic import stable_states
from tracktrav.quasistatic._crossings import PENETRATION_TOL
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.geometry import body_poses, collision_primitives, flipper_hull_vertices
from tracktrav.robot.model import RobotModel
from tracktrav.terrain import generators as gen
from tracktrav.terrain.surface import grid_from_heights
from tracktrav.transforms import matrix_from_rpy

SRC = Path(__file__).resolve().parents[1] / "src"


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


# ------------------------------------------------------------------------------ (a) flippers
#: the sweep of the oracle: MuJoCo's collision from the start angle in steps of this (rad)
SWEEP_STEP = 1e-3


class Placed:
    """The physics scene holding the patch under a state, the robot at its quasi-static pose; the
    height field can be raised (`raise_by`) to collide with the grazing rule's surface."""

    def __init__(self, terrain, robot, state, options):
        self.patch = extract_patch(terrain, robot, state.x, state.y, options.patch_margin)
        h = self.patch.heights_local
        self.scene = get_scene(robot, h.shape[0], terrain.resolution, float(h.max()) + 4 * GRAZE, options.timestep,
                               options.friction)
        self.scene.load_patch(h)
        x, y, z = np.array([state.x, state.y, state.z]) - self.patch.frame.offset
        reset_robot(self.scene, robot, x, y, z, state.roll, state.pitch, state.yaw, state.bogie_angles)

    def raise_by(self, dz: float) -> None:
        self.scene.load_patch(self.patch.heights_local + dz)

    def tolerance(self, robot) -> float:
        """Penetration (m) MuJoCo may report of a hull that touches the surface exactly: its
        collider's convergence tolerance (``opt.ccd_tolerance``) plus the single-precision rounding
        of the height field (normalised by its z scale) and of the hull's vertices (within the
        robot's reach of the pivot), twice for good measure."""
        eps32 = 2.0 ** -24
        return float(self.scene.model.opt.ccd_tolerance + 2 * eps32 * (self.scene.z_scale + robot.reach))


def place_in_scene(terrain, robot, state, options):
    """The physics scene holding the patch under the state, the robot at its quasi-static pose."""
    return Placed(terrain, robot, state, options).scene


def sweep_depths(scene, start, final, step=SWEEP_STEP):
    """MuJoCo's deepest penetration (n,) of each flipper over the angles start, start + step, ...,
    final (each flipper its own range, the final angle included), all turned together (Algorithm 2
    turns each alone: MuJoCo's contacts tell the flippers apart)."""
    n_steps = int(np.ceil(np.max(final - start, initial=0.0) / step))
    worst = np.zeros(len(start))
    scene.model.geom_contype[:] = scene.contype_flippers  # only the flippers against the terrain
    try:
        for j in range(n_steps + 1):
            worst = np.maximum(worst, flipper_penetration(scene, np.minimum(start + j * step, final)))
    finally:
        scene.model.geom_contype[:] = scene.contype
    return worst


FLIPPER_CASES = [
    # the stairs: rise 0.17 m, run 0.29 m, robot at the foot facing up (the first riser at
    # x = 0.5 m; at x = 0.05 m the front flippers meet the nose at their start angle)
    ("stairs", dict(size=4.0, resolution=0.05, rise=0.17, run=0.29, count=5, start=0.5),
     [(-0.1, 0.0, 0.0), (-0.2, 0.0, 0.0), (-0.15, 0.1, 0.3), (0.05, 0.0, 0.0)]),
    ("step", dict(size=4.0, resolution=0.05, height=0.2, position=0.5),
     [(-0.1, 0.0, 0.0), (-0.05, -0.2, 0.5), (0.0, 0.0, 0.0), (-0.9, 0.0, np.pi)]),
    ("rough", dict(size=4.0, resolution=0.05, roughness=0.05, correlation_length=0.2, rng=11),
     [(0.0, 0.0, 0.0), (0.3, -0.4, 1.0), (-0.5, 0.2, -2.0), (0.4, 0.5, 2.5)]),
]


def flipper_failures(terrain, robot, states, options) -> tuple[list[str], int]:
    """MuJoCo's verdicts on the quasi-static flipper angles: (failures, flippers in contact).

    The grazing rule (`tracktrav.geometry.flippers`): a flipper is in contact where its hull
    comes within GRAZE of the surface vertically, i.e. touches the surface raised by GRAZE, and
    the solver's angle is that first touch exactly. So against MuJoCo's collision of the same hull
    on the height field raised by GRAZE, from the start angle in SWEEP_STEP steps to the final
    angle (included), no flipper that turned may penetrate beyond `Placed.tolerance` (MuJoCo's own
    precision: the method itself leaves none); and on the field raised by 2 GRAZE every flipper in
    contact, at its start or after turning, must touch at its final angle. Each flipper ends in
    contact or at its limit. A flipper in contact at its start is where the support solve put it:
    on the height field itself MuJoCo may find it at most `PENETRATION_TOL` (the solve's own bound,
    `tracktrav.quasistatic._crossings`) plus its precision deep.
    """
    contacts = 0
    failures = []
    start = np.array([f.start for f in robot.flippers])
    for x, y, yaw in states:
        state = stable_states(terrain, robot, [(x, y, yaw)], options, strict=True).row(0)
        assert state.status == "rest", (x, y, yaw, state.reason)
        placed = Placed(terrain, robot, state, options)
        tol = placed.tolerance(robot)
        angles = np.asarray(state.flipper_angles, dtype=float)
        touching = np.asarray(state.flipper_in_contact, dtype=bool)
        where = (f"({x:.3f}, {y:.3f}, yaw {np.degrees(yaw):.0f} deg): flippers {np.degrees(angles).round(2)} deg, "
                 f"in contact {touching.astype(int)}")
        turned = angles > start
        at_start = touching & ~turned
        depth = flipper_penetration(placed.scene, start)  # the support solve's pose, on the field itself
        if np.any(depth[at_start] > PENETRATION_TOL + tol):
            failures.append(f"{where}: in contact at the start angle {(depth * 1e3).round(4)} mm deep (bound "
                            f"{(PENETRATION_TOL + tol) * 1e3:.4f} mm)")
        placed.raise_by(GRAZE)
        swept = sweep_depths(placed.scene, start, np.where(turned, angles, start))
        if np.any(swept[turned] > tol):
            failures.append(f"{where}: MuJoCo penetration {(swept * 1e3).round(4)} mm between the start and the "
                            f"final angle (tolerance {tol * 1e3:.4f} mm)")
        placed.raise_by(2 * GRAZE)
        after = flipper_penetration(placed.scene, angles)
        if not np.all(after[touching] > 0.0):
            failures.append(f"{where}: no MuJoCo contact within 2 GRAZE at the final angle "
                            f"({(after * 1e3).round(4)} mm)")
        # Algorithm 2 ends each flipper in contact or at its limit, never part-way
        free = ~touching & ~np.asarray(state.flipper_at_limit, dtype=bool)
        if free.any():
            failures.append(f"{where}: flippers {np.nonzero(free)[0].tolist()} stopped neither in contact nor at "
                            "their limit")
        contacts += int(touching.sum())
    return failures, contacts


@pytest.mark.parametrize("kind, params, states", FLIPPER_CASES, ids=[c[0] for c in FLIPPER_CASES])
def test_flipper_first_contact_matches_mujoco(talos, kind, params, states):
    failures, contacts = flipper_failures(gen.make(kind, **params), talos, states, AssessOptions())
    assert not failures, f"{kind}: " + "; ".join(failures)
    assert contacts > 0  # the cases do exercise contacts


def test_a_hull_edge_crossing_a_terrain_edge_between_vertices(talos):
    """A knife-edge ridge (one diagonal edge of the DEM up, every other vertex far below) crossing
    the flipper's width between its side faces, with both its vertices outside the hull: the
    first contact is the tip wheel's lowest extrusion edge on the ridge, at the angle where the
    hull's lowest point comes down to the ridge's height (computed here from the hull's vertices)."""
    a = compile_robot(talos).arrays
    f = talos.flippers[0]
    verts = flipper_hull_vertices(f)
    drop = 0.25  # the ridge's height below the pivot (m)

    def lowest(alpha):  # (z, x) of the hull's lowest vertex in the hinge frame at alpha
        u0 = np.cos(alpha) * verts[:, 0] + np.sin(alpha) * verts[:, 2]
        u2 = -np.sin(alpha) * verts[:, 0] + np.cos(alpha) * verts[:, 2]
        i = np.argmin(u2)
        return u2[i], u0[i]

    lo, hi = f.start, f.limits[1]  # the lowest point descends monotonically over this range
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lowest(mid)[0] > -drop + GRAZE else (lo, mid)
    expected = 0.5 * (lo + hi)
    x_touch = lowest(expected)[1]
    res = 0.1
    heights = np.full((25, 25), -1.0)
    heights[12, 12] = heights[13, 13] = 0.0  # the ridge: the diagonal edge from (0, 0) to (0.1, 0.1)
    grid = grid_from_heights(heights, (-1.2, -1.2), res)
    # the pivot so that the ridge crosses the width at its middle (y = 0.05) under the lowest point
    cf = np.array([0.05 - x_touch, 0.05, drop])
    Af = np.eye(3)
    vertex = np.empty(3)
    scratch = np.empty(64)
    slope = float(grid.slope_blocks.max())
    k = 0
    alpha, flag, found = first_contact(a, grid, k, slope, Af, cf, vertex, scratch, scratch.copy())
    assert flag == CONTACT and found
    assert alpha == pytest.approx(expected, abs=1e-9)
    # the touching point: on the ridge, strictly inside the width (no terrain vertex, no side face)
    assert vertex[0] == pytest.approx(vertex[1], abs=1e-9) and vertex[2] == pytest.approx(0.0, abs=1e-9)
    assert abs(vertex[1] - cf[1]) < f.width / 2 - 1e-3


def stepfield_3x3(data_file):
    """The 3 x 3 tiling of the NIST stepfield at 2 cm, as `terrain import --tile 3x3 -r 0.02` makes it."""
    path = data_file("nist/stepfield.dae")
    from tracktrav.terrain.io import import_terrain

    return import_terrain(path, 0.02, tile=(3, 3)).terrain


def random_states(terrain, robot, n, seed, margin=0.1):
    """n random (x, y, yaw) whose robot reach stays ``margin`` m inside the terrain."""
    x0, x1, y0, y1 = terrain.bounds
    margin = robot.reach + margin
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(x0 + margin, x1 - margin, n), rng.uniform(y0 + margin, y1 - margin, n),
                            rng.uniform(-np.pi, np.pi, n)])


@pytest.mark.slow
def test_flipper_first_contact_matches_mujoco_on_the_stepfield(talos, data_file):
    terrain = stepfield_3x3(data_file)
    options = AssessOptions()
    candidates = random_states(terrain, talos, 12, 23, margin=options.patch_margin + 0.05)  # room for the patch
    states = [s for s, status in zip(candidates, stable_states(terrain, talos, candidates, options).status)
              if status == "rest"]
    assert len(states) >= 8
    # block edges are cliffs one cell wide: hull edges cross the blocks' top edges between DEM vertices
    failures, contacts = flipper_failures(terrain, talos, states, options)
    assert not failures, f"stepfield ({len(states)} states), {len(failures)} failures: " + "; ".join(failures)
    assert contacts > 0


# --------------------------------------------------------------------------- (b) six bogies
SIX_BOGIES_YAML = textwrap.dedent("""\
    name: six_bogies
    chassis: {size: [0.6, 0.28, 0.16], center: [0.0, 0.0, 0.06], mass: 30.0, com: [0.0, 0.0, 0.04]}
    bogie_differential: false
    tracks:
    """) + "".join(
    f"  - {{name: {side}_{where}, length: 0.14, wheel_radius: 0.06, width: 0.09, lateral_offset: {y},"
    f" x_offset: {x}, mass: 1.5, bogie: {{pivot: [{x}, {y}, 0.0], limits_deg: [-15, 15], stiffness: {k},"
    f" damping: 2.0}}}}\n"
    for side, y in (("left", 0.2), ("right", -0.2))
    for where, x, k in (("front", 0.22, 0.0), ("middle", 0.0, 5.0), ("rear", -0.22, 0.0))) + textwrap.dedent("""\
    flippers:
      - {name: front_left, body: left_front, pivot: [0.29, 0.27, 0.0], direction: forward, length: 0.25,
         radius_pivot: 0.06, radius_tip: 0.035, width: 0.05, limits_deg: [-80, 80], start_deg: -30,
         increment_deg: 2.0, mass: 1.0}
      - {name: rear_right, body: right_rear, pivot: [-0.29, -0.27, 0.0], direction: backward, length: 0.25,
         radius_pivot: 0.06, radius_tip: 0.035, width: 0.05, limits_deg: [-80, 80], start_deg: -30,
         increment_deg: 2.0, mass: 1.0}
    """)

# The per-state kernel that `assess` and `assess_many` run (`solve_rows` is its loop over rows):
# every stage (footprint, support solve, lift, flippers, contacts and centre of mass, costs) with
# the buffers `new_workspace` sizes from the robot. Called directly, it compiles in about half the
# time of the whole parallel batch (38 s against 55 s of CPU here), which keeps this test short.
SIX_BOGIES_SCRIPT = """
import json, sys
import numpy as np
from tracktrav.options import AssessOptions
from tracktrav.quasistatic import _kernel as K
from tracktrav.quasistatic.solver import _kernel_options, _vertex_capacity
from tracktrav.terrain.surface import grid_of as terrain_grid
from tracktrav.robot.compiled import compile_robot
from tracktrav.robot.loading import robot_from_yaml
from tracktrav.terrain import generators as gen
from tracktrav.terrain.surface import grid_from_heights

robot = robot_from_yaml(sys.stdin.read())
compiled = compile_robot(robot)
arrays = compiled.arrays
opts = _kernel_options(robot, AssessOptions())
nb, nf = compiled.n_bogies, compiled.n_flippers


def solve(terrain, x, y, yaw):
    grid = terrain_grid(terrain)
    ws = K.new_workspace(arrays, _vertex_capacity(compiled, terrain.resolution))
    f, bogie, flip = np.empty(K.N_FLOAT), np.empty(nb), np.empty(nf)
    flag, contacts = np.zeros(nf, np.int8), np.empty((256, 3))
    status, steps, kept, found = K.solve_state(arrays, grid, (float(x), float(y), float(yaw)), opts, ws,
                                                (f, bogie, flip, flag, contacts))
    return [int(status), float(f[K.Z]), float(f[K.ROLL]), float(f[K.PITCH]), bogie.tolist(), flip.tolist(),
            [float(f[K.G_COST]), float(f[K.O_COST]), float(f[K.A_COST])]]


out = {"n_bogie_vars": compiled.n_bogie_vars, "n_bogies": nb, "plane": [], "rough": []}
for slope_deg, yaw_deg in ((0.0, 0.0), (12.0, 0.0), (8.0, 180.0)):
    terrain = gen.plane(3.0, 0.05, slope=np.radians(slope_deg))
    out["plane"].append([slope_deg, yaw_deg] + solve(terrain, 0.0, 0.0, np.radians(yaw_deg)))
rough = gen.rough(3.0, 0.05, roughness=0.04, rng=5)
rng = np.random.default_rng(2)
for x, y, yaw in zip(rng.uniform(-0.5, 0.5, 12), rng.uniform(-0.5, 0.5, 12), rng.uniform(-np.pi, np.pi, 12)):
    out["rough"].append(solve(rough, x, y, yaw))
print("RESULT " + json.dumps(out))
"""


def _six_bogies_job() -> BackgroundJob:
    """The script under NUMBA_BOUNDSCHECK=1 with a numba cache of its own (a fresh compilation)."""
    job_env = dict(os.environ, NUMBA_BOUNDSCHECK="1",
                   PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    return BackgroundJob([sys.executable, "-c", SIX_BOGIES_SCRIPT], 600, env=job_env, input=SIX_BOGIES_YAML,
                         folder_env="NUMBA_CACHE_DIR")


# its compilation (over a minute of CPU) starts when collection finishes and runs beside the suite
BACKGROUND = {"test_six_independent_bogies_under_boundscheck": _six_bogies_job}


@pytest.mark.slow
def test_six_independent_bogies_under_boundscheck(background_job):
    proc = background_job.result()
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert line, proc.stdout[-2000:]
    out = json.loads(line[-1][len("RESULT "):])
    assert out["n_bogie_vars"] == 6 and out["n_bogies"] == 6
    rest = K.S_REST
    for slope_deg, yaw_deg, status, z, roll, pitch, bogies, flippers, costs in out["plane"]:
        assert status == rest, (slope_deg, yaw_deg, status)
        slope = np.radians(slope_deg)
        expected_pitch = -slope if yaw_deg == 0 else slope  # facing down the slope at 180 deg
        assert pitch == pytest.approx(expected_pitch, abs=np.radians(0.05)), (slope_deg, yaw_deg)
        assert roll == pytest.approx(0.0, abs=np.radians(0.05))
        np.testing.assert_allclose(bogies, 0.0, atol=1e-3)
        # every track bottom (0.06 m below the base frame) on the plane
        assert z == pytest.approx(0.06 / np.cos(slope), abs=5e-4)
        assert np.isfinite(flippers).all() and np.isfinite(costs).all()
    assert len(out["rough"]) == 12
    results = (K.S_REST, K.S_NOT_CONVERGED, K.S_TIPPED, K.S_SLIDES)  # the statuses that have values
    for status, z, roll, pitch, bogies, flippers, costs in out["rough"]:
        assert status in results, status
        assert np.isfinite([z, roll, pitch, *bogies, *flippers]).all()
        assert np.all(np.abs(bogies) <= np.radians(15) + 1e-9)
    assert sum(r[0] == rest for r in out["rough"]) >= 9


# ----------------------------------------------------------------------- (c) the stepfield
def inside_depth(robot, state, points) -> np.ndarray:
    """How deep (m, > 0 inside, <= 0 outside) each world point lies inside the chassis box or a
    track's stadium (its belt box and two wheel cylinders) at the state's pose."""
    R = matrix_from_rpy(state.roll, state.pitch, state.yaw)
    base = (points - np.array([state.x, state.y, state.z])) @ R  # R^T (p - T), row-wise
    poses = body_poses(robot, state.bogie_angles, state.flipper_angles)
    depth = np.full(len(points), -np.inf)
    for prim in collision_primitives(robot):
        if prim.kind == "hull":
            continue  # flippers: part (a)
        Rb, pb = poses[prim.body]
        p = (base - pb) @ Rb - np.asarray(prim.pos)
        if prim.kind == "box":
            d = np.min(np.asarray(prim.size) - np.abs(p), axis=1)
        else:  # cylinder, axis along y: size = (radius, half width)
            r, hw = prim.size
            d = np.minimum(r - np.hypot(p[:, 0], p[:, 2]), hw - np.abs(p[:, 1]))
        depth = np.maximum(depth, d)
    return depth


def test_no_stepfield_vertex_inside_the_chassis_or_tracks(talos, data_file):
    terrain = stepfield_3x3(data_file)
    states = random_states(terrain, talos, 20, 17)
    batch = stable_states(terrain, talos, states, AssessOptions())
    xs, ys = terrain.xy_grid()
    vertices = np.column_stack([xs.ravel(), ys.ravel(), terrain.heights.ravel()])
    checked = 0
    worst = -np.inf
    for i, (x, y, yaw) in enumerate(states):
        if batch.status[i] not in ("rest", "not_converged", "tipped_over"):
            continue
        near = vertices[np.hypot(vertices[:, 0] - x, vertices[:, 1] - y) <= talos.reach]
        near = near[np.isfinite(near[:, 2])]

        pose = SimpleNamespace(x=x, y=y, yaw=yaw, z=batch.z[i], roll=batch.roll[i], pitch=batch.pitch[i],
                               bogie_angles=batch.bogie_angles[i], flipper_angles=batch.flipper_angles[i])
        d = inside_depth(talos, pose, near)
        worst = max(worst, float(d.max()))
        assert d.max() <= 1e-6, (f"state {i} (x={x:.3f}, y={y:.3f}, yaw={np.degrees(yaw):.1f} deg, "
                                 f"{batch.status[i]}): a DEM vertex {d.max() * 1e3:.3f} mm inside the base")
        checked += 1
    assert checked >= 15, f"only {checked} of 20 states gave a pose: {batch.status}"
