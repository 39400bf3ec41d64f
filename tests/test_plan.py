"""The planner: lattice geometry (analytic), paths on scenes with known answers, the cache, JSON, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import TEST_DATA
from tracktrav import InputError, Path, PlanWeights, RobotModel, Terrain, plan
from tracktrav.plan import evaluate as evaluate_module
from tracktrav.plan.lattice import build_primitives
from tracktrav.quasistatic import stable_states
from tracktrav.robot.loading import load_robot
from tracktrav.terrain import generators

#: only length and turning cost: on a plane the cheapest path is the shortest
GEOMETRY = PlanWeights(G=0.0, O=0.0, A=0.0)
#: a coarse lattice for the scenes with obstacles (22.5 deg headings), to keep the tests short
COARSE = dict(headings=16, arc_turns=(1, 2), spin_turns=(1, 2, 4))


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


@pytest.fixture(scope="module")
def mast():
    return load_robot(TEST_DATA / "talos_mast.yaml")


def _flat(size=(8.0, 6.0)):
    return generators.plane(size=size, resolution=0.05)


# ---------------------------------------------------------------- lattice
def test_primitives_end_on_lattice_points_with_their_headings():
    n, spacing = 72, 0.2
    prims = build_primitives(n, 0.3, spacing, 0.8, 0.25)
    for k, fan in enumerate(prims):
        for p in fan:
            end = p.offsets[-1]
            np.testing.assert_allclose(end[:2], [p.dj * spacing, p.di * spacing], atol=1e-12)
            expected = 0.3 + ((k + p.dk) % n) * 2 * math.pi / n
            assert abs(math.remainder(end[2] - expected, 2 * math.pi)) < 1e-12
            if p.kind == "spin":
                assert p.di == p.dj == 0 and p.length == 0.0
            else:  # a curve between the two points is no shorter than their distance, the samples at most 0.25 m apart
                assert p.length >= math.hypot(p.di, p.dj) * spacing - 1e-9 >= spacing - 1e-9
                assert p.ds.max() <= 0.25 + 1e-9


def test_straight_moves_follow_the_heading_within_the_lattice_rounding():
    # the best lattice point between 0.8 and 1.2 m is within half the angle between neighbouring points
    prims = build_primitives(72, 0.0, 0.2, 0.8, 0.25)
    for k, fan in enumerate(prims):
        fwd = next(p for p in fan if p.kind == "forward")
        back = next(p for p in fan if p.kind == "backward")
        direction = math.atan2(fwd.di, fwd.dj)
        heading = k * 2 * math.pi / 72
        # the angular gap between lattice points at radius >= 4 spacings is at most atan(1 / 4)
        assert abs(math.remainder(direction - heading, 2 * math.pi)) <= math.atan(1 / 4) / 2 + 1e-9
        assert (back.di, back.dj) == (-fwd.di, -fwd.dj) and back.reverse
        np.testing.assert_allclose(back.ds.sum(), fwd.ds.sum(), rtol=1e-12)


def test_move_along_an_axis_is_a_straight_segment_sampled_evenly():
    fwd = next(p for p in build_primitives(8, 0.0, 0.2, 0.8, 0.25)[0] if p.kind == "forward")
    assert (fwd.di, fwd.dj) == (0, 4)
    np.testing.assert_allclose(fwd.offsets, [[0.2, 0, 0], [0.4, 0, 0], [0.6, 0, 0], [0.8, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(fwd.ds, 0.2, atol=1e-12)


# ---------------------------------------------------------------- paths with known answers
def test_plane_path_along_the_start_heading_is_the_straight_line(talos):
    # lattice anchored at the start: a goal 4 m ahead along the start yaw (26.57 deg: lattice points
    # (2, 1) per spacing lie on it) is reached by straight moves only
    yaw = math.atan2(1, 2)
    start = (-2.0, -1.0, yaw)
    goal = (-2.0 + 4 * 0.2 * 2 * 2, -1.0 + 4 * 0.2 * 2)
    p = plan(_flat(), talos, start, goal, weights=GEOMETRY, heuristic_weight=1.0)
    assert p.found
    np.testing.assert_allclose(p.length, math.hypot(goal[0] - start[0], goal[1] - start[1]), rtol=1e-12)
    assert set(p.moves[1:]) == {"forward"}
    assert all(s == "rest" for s in p.status)


def test_plane_path_off_the_heading_is_near_the_straight_line(talos):
    # any goal: the path is no shorter than the straight line to the goal's lattice node, and no longer
    # than the straight line plus the misfit of the lattice: a first turn of at most 180 deg costs
    # turn * pi, the rest is straight moves whose direction misses by at most atan(1/4)/2
    start, goal = (-2.5, -1.5, 0.0), (2.3, 1.7)
    p = plan(_flat(), talos, start, goal, weights=GEOMETRY, heuristic_weight=1.0)
    assert p.found
    end = p.states[-1, :2]
    assert np.hypot(*(end - goal)) <= 0.2 / math.sqrt(2) + 1e-9
    straight = math.hypot(*(end - np.array(start[:2])))
    assert p.length >= straight - 1e-9
    assert p.length <= straight / math.cos(math.atan(1 / 4) / 2) + 2 * 0.8
    assert p.cost <= straight / math.cos(math.atan(1 / 4) / 2) + 2 * 0.8 + GEOMETRY.turn * math.pi


def _wall(nan: bool):
    t = _flat((6.0, 6.0))
    h = t.heights.copy()
    x, y = t.xy_grid()
    wall = (np.abs(x) <= 0.15) & (y <= 0.3)
    h[wall] = np.nan if nan else 1.0
    return Terrain(h, t.resolution, t.origin), wall


@pytest.mark.parametrize("nan", [True, False], ids=["unknown_wall", "tall_block"])
def test_a_wall_forces_a_detour_around_its_end(talos, nan):
    terrain, wall = _wall(nan)
    start, goal = (-1.8, -1.2, 0.0), (1.8, -1.2)
    p = plan(terrain, talos, start, goal, **COARSE)
    assert p.found and all(s == "rest" for s in p.status)
    # the robot's centre must pass the wall's line x = 0 beyond its end y = 0.3 (for an unknown wall
    # also beyond the footprint rule's reach + 1.5 cells), so the path is at least that detour long
    clear = 0.3 + (talos.reach + math.sqrt(2) * 0.05 if nan else 0.0)
    detour = math.hypot(1.8, clear + 1.2) * 2
    assert p.length >= detour - 0.2
    crossing = np.flatnonzero(np.diff(np.sign(p.states[:, 0])) != 0)
    assert len(crossing) and np.all(p.states[crossing, 1] >= clear - 0.2)
    # no waypoint's chassis footprint covers the wall
    x, y = terrain.xy_grid()
    for w in range(len(p)):
        near = np.hypot(x - p.states[w, 0], y - p.states[w, 1]) <= 0.22
        assert not (near & wall).any()


def _side_hill():
    """Flat ground, and for |x| < 1.2 a hillside whose cross-slope (28 deg, along +y) starts at y = -1.5;
    south of it (y < -1.5) the ground stays flat, so a detour exists."""
    t = generators.plane(size=(12.0, 8.0), resolution=0.05)
    x, y = t.xy_grid()
    tau = 0.4
    u = y + 1.5
    rise = np.where(u <= 0, 0.0, np.where(u < tau, u**2 / (2 * tau), u - tau / 2)) * math.tan(math.radians(28))
    across = np.clip((np.abs(x) - 1.2) / 1.6, 0.0, 1.0)
    taper = np.cos(across * math.pi / 2) ** 2
    return Terrain(rise * taper, t.resolution, t.origin)


def test_a_cross_slope_that_tips_the_robot_is_avoided(mast):
    terrain = _side_hill()
    # the direct route along y = 0 tips the robot on the hillside: the oracle is the solver itself
    line = np.column_stack([np.linspace(-0.6, 0.6, 5), np.zeros(5), np.zeros(5)])
    b = stable_states(terrain, mast, line, keep_contacts=False)
    assert (np.nan_to_num(b.A) >= 1).any() or "tipped_over" in b.status
    # the mast robot's A is about 0.8 on flat ground (rate about 1.9): a greedier search
    p = plan(terrain, mast, (-4.0, 0.0, 0.0), (4.0, 0.0), max_states=60_000, heuristic_weight=2.5, **COARSE)
    assert p.found, p.reason
    assert all(s == "rest" for s in p.status) and p.A.max() < 1.0
    # so the path leaves the straight line where the hill is: south, towards the flat ground
    over_hill = np.abs(p.states[:, 0]) < 1.2
    assert over_hill.any() and p.states[over_hill, 1].max() < -0.5


# ---------------------------------------------------------------- the cache
def test_the_cache_never_evaluates_a_state_twice(talos, monkeypatch):
    seen = []
    real = evaluate_module.StateEvaluator._store

    def spy(self, states):
        seen.append(self.keys(states))
        return real(self, states)

    monkeypatch.setattr(evaluate_module.StateEvaluator, "_store", spy)
    terrain, _ = _wall(False)
    p = plan(terrain, talos, (-1.8, -1.2, 0.0), (1.8, -1.2), **COARSE)
    keys = [k for batch in seen for k in batch]
    assert len(keys) == len(set(keys)) == p.stats["states_evaluated"]
    assert p.stats["cache_hits"] > 0


def test_evaluator_counts_hits_and_repeats_within_a_batch(talos):
    ev = evaluate_module.StateEvaluator(_flat(), talos, "quasistatic", __import__("tracktrav").AssessOptions(),
                                        PlanWeights(), (0.0, 0.0), 0.0, 72)
    s = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    rows = ev.rows(s)
    assert rows[0] == rows[2] != rows[1] and ev.evaluated == 2 and ev.hits == 1
    again = ev.rows(s[:2] + np.array([1e-9, 0.0, 2 * math.pi]))  # the same states, yaw a turn later
    np.testing.assert_array_equal(again, rows[:2])
    assert ev.evaluated == 2 and ev.hits == 3 and ev.batches == 1


# ---------------------------------------------------------------- results
def test_path_json_round_trip(talos, tmp_path):
    p = plan(_flat(), talos, (-2.0, 0.0, 0.0), (1.0, 1.0, math.radians(90)))
    assert p.found
    assert abs(math.remainder(p.states[-1, 2] - math.radians(90), 2 * math.pi)) < 1e-9
    p.save(tmp_path / "p.json")
    q = Path.load(tmp_path / "p.json")
    for name in ("states", "pose", "flipper_angles", "bogie_angles", "G", "O", "A", "s", "reverse", "explored"):
        np.testing.assert_allclose(getattr(q, name), getattr(p, name), rtol=1e-12, atol=1e-12, err_msg=name)
    assert q.status == p.status and q.moves == p.moves and q.flipper_names == p.flipper_names
    assert q.cost == pytest.approx(p.cost, rel=1e-12) and q.stats == p.stats and q.lattice == p.lattice


def test_waypoints_carry_the_solver_state(talos):
    terrain = generators.rough(size=6.0, resolution=0.05, roughness=0.03, rng=np.random.default_rng(3))
    p = plan(terrain, talos, (-1.5, 0.0, 0.0), (1.5, 0.5))
    b = stable_states(terrain, talos, p.states, keep_contacts=False)
    np.testing.assert_allclose(p.pose[:, 2], b.z, atol=1e-12)
    np.testing.assert_allclose(p.flipper_angles, b.flipper_angles, atol=1e-12)
    np.testing.assert_allclose(np.column_stack([p.G, p.O, p.A]), np.column_stack([b.G, b.O, b.A]), atol=1e-12)
    # the cost is the trapezoid of the rates over the driven distances (`plan.weights`), by the
    # formula here from the waypoints' G, O, A (turning in place: `turn` metres per radian)
    w = PlanWeights(**p.weights)
    rate = 1.0 + w.G * p.G + w.O * p.O + w.A * p.A
    turned = np.abs(np.angle(np.exp(1j * np.diff(p.states[:, 2]))))
    ds = np.where(np.diff(p.s) > 1e-9, np.diff(p.s), w.turn * turned)
    factor = np.where(p.reverse[1:], w.reverse, 1.0)
    assert p.cost == pytest.approx(np.sum(ds * factor * (rate[:-1] + rate[1:]) / 2), rel=1e-9)
    assert p.cost > p.length


def test_chassis_contact_is_found_from_the_contacts(talos):
    c = talos.chassis
    bottom = c.center[2] - c.size[2] / 2
    pose = np.array([[1.0, 2.0, 0.3, 0.0, 0.0, math.pi / 2]])
    # a point under the chassis centre, rotated into the world by the yaw, and one beside the chassis
    under = np.array([[1.0, 2.0, 0.3 + bottom]])
    beside = np.array([[1.0 - (c.size[1] / 2 + 0.05), 2.0, 0.3 + bottom]])
    assert evaluate_module.chassis_contacts(talos, [under], pose)[0]
    assert not evaluate_module.chassis_contacts(talos, [beside], pose)[0]
    assert not evaluate_module.chassis_contacts(talos, [under - [0, 0, 0.05]], pose)[0]


def test_no_path_when_unknown_terrain_encloses_the_goal(talos):
    t = _flat((8.0, 8.0))
    x, y = t.xy_grid()
    r = np.hypot(x - 2.0, y)
    h = np.where((r > 1.6) & (r < 1.8), np.nan, t.heights)
    p = plan(Terrain(h, t.resolution, t.origin), talos, (-2.5, 0.0, 0.0), (2.0, 0.0), **COARSE)
    assert not p.found and "known terrain" in p.reason and len(p) == 0


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("start, goal, words", [
    ((9.0, 0.0, 0.0), (1.0, 0.0), "start (x=9.000, y=0.000) is off the map"),
    ((0.0, 0.0, 0.0), (0.0, -2.8), "goal (x=0.000, y=-2.800) is off the map for robot"),
    ((-3.9, 0.0, 0.0), (1.0, 0.0), "start (x=-3.900, y=0.000) is off the map for robot"),
    ((0.0, 0.0, 0.0), (9.0, 9.0), "goal (x=9.000, y=9.000) is off the map"),
])
def test_start_or_goal_off_the_map(talos, start, goal, words):
    with pytest.raises(InputError, match=r"^" + words.replace("(", r"\(").replace(")", r"\)")):
        plan(_flat(), talos, start, goal)


def test_start_or_goal_on_unknown_cells(talos):
    t = _flat()
    h = t.heights.copy()
    x, y = t.xy_grid()
    h[np.hypot(x - 2.0, y) < 0.3] = np.nan
    t = Terrain(h, t.resolution, t.origin)
    with pytest.raises(InputError, match="goal .* is on unknown terrain"):
        plan(t, talos, (-2.0, 0.0, 0.0), (2.0, 0.3))
    with pytest.raises(InputError, match="start .* is on unknown terrain"):
        plan(t, talos, (2.5, 0.0, 0.0), (-2.0, 0.0))


def test_start_or_goal_that_is_not_a_rest(mast):
    steep = generators.plane(size=6.0, resolution=0.05, slope=math.radians(32), aspect=math.pi / 2)
    with pytest.raises(InputError, match=r"start .* is not a traversable rest: tipped_over"):
        plan(steep, mast, (0.0, 0.0, 0.0), (0.0, 1.0))
    # the tall robot rests across a 20 deg side hill, but 29 deg off that heading its contacts cannot
    # hold the yaw moment: it slides (physics: it slides off, turning 59 deg)
    side_hill = generators.plane(size=6.0, resolution=0.05, slope=math.radians(20), aspect=math.pi / 2)
    with pytest.raises(InputError, match=r"goal .* is not a traversable rest: slides"):
        plan(side_hill, mast, (0.0, 0.0, 0.0), (0.0, 1.0, math.radians(29)))


@pytest.mark.parametrize("weights, words", [
    ({"G": -1.0}, "plan weight G must be >= 0"), ({"A": -0.1}, "plan weight A must be >= 0"),
    ({"reverse": 0.5}, "plan weight reverse must be >= 1"), ({"O": float("nan")}, "plan weight O must be a finite"),
    ({"X": 1.0}, "unknown plan weight"),
])
def test_bad_weights(talos, weights, words):
    with pytest.raises(InputError, match=words):
        plan(_flat(), talos, (0.0, 0.0, 0.0), (1.0, 0.0), weights=weights)


@pytest.mark.parametrize("goal", [(1.0,), (1.0, "north"), (1.0, 0.0, 0.0, 1.0)])
def test_bad_goal(talos, goal):
    with pytest.raises(InputError, match="goal"):
        plan(_flat(), talos, (0.0, 0.0, 0.0), goal)


# ---------------------------------------------------------------- the 2-D baseline (bench/plan_baseline.py)
@pytest.fixture(autouse=False)
def bench_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(TEST_DATA.parents[1] / "bench"))


def test_baseline_features_on_a_plane_are_its_slope_and_nothing_else(talos, bench_on_path):
    from plan_baseline import footprint_features
    from tracktrav.plan.lattice import build_lattice

    t = generators.plane(size=6.0, resolution=0.05, slope=math.radians(20), aspect=0.3)
    lat = build_lattice(t, (0.0, 0.0, 0.0), cells=4, n_yaw=8, step=0.8, sample_step=0.25,
                        arc_turns=(1,), spin_turns=(1,))
    slope, step, rough = footprint_features(t, lat, 0.3)
    inner = (slice(5, -5), slice(5, -5))
    np.testing.assert_allclose(slope[inner], math.radians(20), atol=1e-9)
    np.testing.assert_allclose(rough[inner], 0.0, atol=1e-6)
    # the steepest rise over a 5 x 5 cell square (diagonal 0.2 * sqrt(2) m, at most) of a 20 deg plane
    bound = math.tan(math.radians(20)) * 0.2 * math.sqrt(2)
    assert np.all(step[inner] <= bound + 1e-9) and np.all(step[inner] >= math.tan(math.radians(20)) * 0.2 - 1e-9)


def test_baseline_goes_straight_on_a_plane_and_stops_at_a_tall_step(talos, bench_on_path):
    from plan_baseline import baseline_plan
    from tracktrav.plan.lattice import build_lattice

    t = _flat()
    lat = build_lattice(t, (-2.0, 0.0, 0.0), cells=4, n_yaw=8, step=0.8, sample_step=0.25,
                        arc_turns=(1,), spin_turns=(1,))
    b = baseline_plan(t, talos, lat, (-2.0, 0.0, 0.0), (2.0, 0.0))
    assert b.found and b.length == pytest.approx(4.0, abs=1e-9)
    np.testing.assert_allclose(b.states[:, 1], 0.0, atol=1e-12)
    step = generators.step(size=(8.0, 6.0), resolution=0.05, height=0.25)
    b = baseline_plan(step, talos, lat, (-2.0, 0.0, 0.0), (2.0, 0.0))
    assert not b.found and b.blocked[:, lat.nearest(0.0, 0.0)[1]].all()


def test_a_limit_below_a_states_A_makes_it_untraversable(talos):
    # on flat ground TALOS's A is about 0.05: a limit under it leaves no traversable start
    with pytest.raises(InputError, match=r"start .* is not a traversable rest: rest: A >= 0.01"):
        plan(_flat(), talos, (0.0, 0.0, 0.0), (1.0, 0.0), a_limit=0.01)
    with pytest.raises(InputError, match=r"a_limit must lie in \(0, 1\]"):
        plan(_flat(), talos, (0.0, 0.0, 0.0), (1.0, 0.0), a_limit=1.5)


def test_free_nodes_is_the_solvers_footprint_rule(talos):
    from tracktrav.plan.heuristic import free_nodes
    from tracktrav.plan.lattice import build_lattice
    from tracktrav.terrain.surface import FOOTPRINT_OK, footprint_code, grid_of

    t = _flat((6.0, 5.0))
    rng = np.random.default_rng(5)
    h = t.heights.copy()
    for _ in range(6):
        i, j = rng.integers(0, h.shape[0]), rng.integers(0, h.shape[1])
        h[max(0, i - 3):i + 3, max(0, j - 3):j + 3] = np.nan
    t = Terrain(h, t.resolution, t.origin)
    lat = build_lattice(t, (0.013, -0.021, 0.0), cells=3, n_yaw=8, step=0.6, sample_step=0.25,
                        arc_turns=(1,), spin_turns=(1,))
    free = free_nodes(t, lat, talos.reach)
    grid = grid_of(t)
    rows, cols = lat.shape
    expected = np.zeros_like(free)
    for i in range(rows):
        for j in range(cols):
            x, y = lat.xy(i, j)
            expected[i, j] = footprint_code(grid, float(x), float(y), float(talos.reach))[0] == FOOTPRINT_OK
    np.testing.assert_array_equal(free, expected)
    assert 0 < free.sum() < free.size


def test_plan_with_physics_states(talos):
    # a tiny problem: MuJoCo settles every state of the search (on a plane it rests level)
    p = plan(generators.plane(size=4.0, resolution=0.05), talos, (-0.4, 0.0, 0.0), (0.4, 0.0), method="physics",
             headings=8, workers=1)
    assert p.found and p.method == "physics" and p.length == pytest.approx(0.8, abs=1e-9)
    assert all(s == "rest" for s in p.status)
    np.testing.assert_allclose(p.pose[:, 3:5], 0.0, atol=math.radians(1))
    assert p.lattice["arc_turns"] == [1] and p.lattice["spin_turns"] == [1]  # 45 deg headings: every turn is one


# ---------------------------------------------------------------- only what holds (issue 20)
def test_only_a_rest_is_traversable_whatever_new_status_the_solver_adds(talos, monkeypatch):
    import tracktrav.quasistatic as qs

    real = qs.stable_states

    class Renamed:  # the solver's batch with a status it may add later ("slides") on half the states
        def __init__(self, b):
            self._b = b
            self.status = ["slides" if k % 2 else s for k, s in enumerate(b.status)]
            self.reason = ["the pin holds it" if k % 2 else r for k, r in enumerate(b.reason)]

        def __getattr__(self, name):
            return getattr(self._b, name)

    monkeypatch.setattr(qs, "stable_states", lambda *a, **k: Renamed(real(*a, **k)))
    ev = evaluate_module.StateEvaluator(_flat(), talos, "quasistatic", __import__("tracktrav").AssessOptions(),
                                        PlanWeights(), (0.0, 0.0), 0.0, 72)
    rows = ev.rows(np.column_stack([np.linspace(-1, 1, 6), np.zeros(6), np.zeros(6)]))
    assert ev.traversable[rows].tolist() == [True, False] * 3
    assert [ev.status[r] for r in rows] == ["rest", "slides"] * 3


class _AnalyticEvaluator:
    """Rests given by formulas of x (the continuity rule's oracle): z(x) and pitch(x), every state traversable."""

    def __init__(self, z, pitch):
        self.z, self.pitch = z, pitch
        self.states = np.zeros((0, 3))
        self.pose = np.zeros((0, 6))
        self.traversable = np.zeros(0, bool)

    def rows(self, states):
        base = len(self.states)
        x = states[:, 0]
        pose = np.column_stack([x, states[:, 1], self.z(x), np.zeros(len(x)), self.pitch(x), states[:, 2]])
        self.states = np.concatenate([self.states, states])
        self.pose = np.concatenate([self.pose, pose])
        self.traversable = np.concatenate([self.traversable, np.ones(len(x), bool)])
        return np.arange(base, base + len(states))


@pytest.mark.parametrize("name, z, pitch, passes", [
    # a 30 deg ramp: z rises 0.115 m per 0.2 m, under the 45 deg rule without refining
    ("ramp", lambda x: np.tan(math.radians(30)) * np.clip(x, 0, None), lambda x: 0 * x, True),
    # a 56 deg rise 0.3 m tall: too steep at 0.2 m, passed once refined (0.04 m per 2.5 cm)
    ("steep", lambda x: np.clip(1.5 * (x + 0.1), 0, 0.3), lambda x: 0 * x, True),
    # the foot of a wall and its top: a 1.2 m jump at x = 0.07 stays a jump at every spacing
    ("wall", lambda x: np.where(x > 0.07, 1.2, 0.0), lambda x: 0 * x, False),
    # the pitch flips by 50 deg within a centimetre: faster than a wheel of 4 cm can roll over an edge
    ("flip", lambda x: 0 * x, lambda x: np.where(x > 0.07, math.radians(-25), math.radians(25)), False),
])
def test_continuity_refines_steep_moves_and_refuses_jumps(name, z, pitch, passes):
    from tracktrav.plan.continuity import continuous

    ev = _AnalyticEvaluator(z, pitch)
    rows = ev.rows(np.array([[-0.1, 0.0, 0.0], [0.1, 0.0, 0.0]]))
    ok = continuous(ev, rows[:1], rows[1:], np.array([0.2]), wheel=0.04, d_min=0.025)
    assert bool(ok[0]) is passes
    # refining halves the spacing down to d_min at most: 0.2 / 2^3 = 0.025
    assert len(ev.states) <= 2 + 2 ** 3


def test_tall_cells_are_the_faces_taller_than_the_step_limit_dilated_by_the_inner_disk(talos):
    from tracktrav.plan import geometry

    t = _flat((6.0, 4.0))
    x, y = t.xy_grid()
    wall = np.abs(x) <= 0.3
    for height, blocked in ((geometry.step_limit(talos) - 0.02, False), (geometry.step_limit(talos) + 0.02, True)):
        tall = geometry.tall_cells(Terrain(np.where(wall, height, 0.0), t.resolution, t.origin), talos)
        assert bool(tall.any()) is blocked
    tall = geometry.tall_cells(Terrain(np.where(wall, 1.2, 0.0), t.resolution, t.origin), talos)
    # a cell is tall when a face (x = +/-0.3, within 0.1 m of a cell that straddles it) lies within the
    # inner disk (0.25 m for TALOS): |x| within 0.3 +/- (0.25 + 0.1), up to one cell of the DEM's rounding
    reach = geometry.inner_radius(talos) + geometry.EDGE_RADIUS
    d = np.abs(np.abs(x) - 0.3)
    assert tall[d < reach - 0.05].all() and not tall[d > reach + 0.05].any()


def test_least_rates_on_planes_never_exceed_the_solvers(talos, mast):
    # the geometric bound is exact on a plane: every heading's rate is at least it
    from tracktrav.options import weights_for
    from tracktrav.options import AssessOptions
    from tracktrav.plan import geometry

    w = PlanWeights()
    yaws = np.linspace(0, 2 * math.pi, 8, endpoint=False)
    for robot in (talos, mast):
        for deg in (0.0, 15.0, 25.0):
            t = generators.plane(size=4.0, resolution=0.05, slope=math.radians(deg), aspect=0.4)
            lb = geometry.rate_bounds(t, robot, w, weights_for(robot, AssessOptions()))
            b = stable_states(t, robot, np.column_stack([np.zeros(8), np.zeros(8), yaws]), keep_contacts=False)
            rest = np.array([s == "rest" for s in b.status])
            centre = lb[t.shape[0] // 2, t.shape[1] // 2]
            assert centre >= 1.0
            assert np.all(w.rates(b.G, b.O, b.A)[rest] >= centre - 1e-9), (robot.name, deg)


def test_the_heuristic_sees_a_wall_and_the_plan_takes_its_gap(talos):
    # 8 m x 6 m, a 1.2 m wall along x = 0 with a 1.6 m gap at |y| < 0.8; start and goal 1.5 m north of the gap
    t = _flat((8.0, 6.0))
    x, y = t.xy_grid()
    terrain = Terrain(np.where((np.abs(x) <= 0.3) & (np.abs(y) >= 0.8), 1.2, 0.0), t.resolution, t.origin)
    p = plan(terrain, talos, (-2.0, 1.6, 0.0), (2.0, 1.6), **COARSE)
    assert p.found, p.reason
    crossing = p.states[np.abs(p.states[:, 0]) <= 0.3]
    assert len(crossing) and np.abs(crossing[:, 1]).max() < 0.8
    # the heuristic already knew the detour: the straight line is blocked, so the search stays small
    assert p.stats["states_evaluated"] < 2_000


@pytest.mark.parametrize("yaw", [0.0, math.atan2(1, 2)], ids=["axis", "26.6deg"])
def test_with_default_settings_a_plane_path_along_the_start_heading_is_straight(talos, yaw):
    start = (-2.5, -1.0, yaw)
    goal = (start[0] + 4.8 * math.cos(yaw), start[1] + 4.8 * math.sin(yaw))
    p = plan(_flat(), talos, start, goal)
    assert p.found
    u = np.array([math.cos(yaw), math.sin(yaw)])
    off = (p.states[:, :2] - start[:2]) @ np.array([-u[1], u[0]])
    assert np.abs(off).max() <= 0.2 + 1e-9  # within one lattice spacing of the straight line
    assert p.cost <= p.stats["searched_cost"] + 1e-9  # the shortcut pass never makes a path dearer


def test_cli_default_weight_is_the_planners():
    from tracktrav.cli import plan as cli_plan
    from tracktrav.plan import planner

    assert cli_plan.DEFAULT_HEURISTIC_WEIGHT == planner.DEFAULT_HEURISTIC_WEIGHT


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["incline 15 deg", "cross-slope 20 deg"])
def test_short_paths_are_physics_rests_at_every_waypoint(talos, mast, scene):
    # the oracle is MuJoCo: every waypoint a physics rest within the 2 deg and 2 cm of the plan's pose
    # (where the two stabilisers disagree, at a step's edge say, bench/bench_plan.py reports it)
    from tracktrav.plan.verify import verify_path

    if scene == "incline 15 deg":
        terrain, robot = generators.plane(size=5.0, resolution=0.05, slope=math.radians(15)), talos
    else:
        terrain, robot = generators.plane(size=5.0, resolution=0.05, slope=math.radians(20), aspect=math.pi / 2), mast
    p = plan(terrain, robot, (-0.8, 0.0, 0.0), (0.8, 0.0))
    assert p.found, p.reason
    rep = verify_path(terrain, robot, p, angle_tol_deg=2.0, z_tol=0.02, workers=1)
    assert rep["not_rest"] == 0 and rep["disagree"] == 0, rep["disagreements"]


def test_start_or_goal_beside_a_tall_face(talos):
    t = _flat()
    x, _ = t.xy_grid()
    wall = Terrain(np.where(np.abs(x) <= 0.3, 1.2, 0.0), t.resolution, t.origin)
    with pytest.raises(InputError, match=r"^start \(x=-0.400, y=0.000\) is not traversable: a face taller than the "
                                         r"robot's step limit \(0.43 m\) lies within 0.25 m of the base$"):
        plan(wall, talos, (-0.4, 0.0, 0.0), (-2.0, 0.0))
    with pytest.raises(InputError, match=r"^goal \(x=0.400, y=0.000\) is not traversable"):
        plan(wall, talos, (2.0, 0.0, 0.0), (0.4, 0.0))
