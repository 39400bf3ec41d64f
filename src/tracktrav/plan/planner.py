"""`plan`: from a DEM, a robot, a start and a goal to a `Path` with its flipper schedule.

Stages (each timed in ``Path.stats["timings_ms"]``, milliseconds): ``lattice`` (nodes and moves), ``heuristic`` (free
nodes and the distance to the goal), ``checks`` (the start and goal states), ``search`` (A*; its
``solver`` share is the stabiliser's time) and ``path`` (the waypoints).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .._checks import check_finite_float, check_method
from ..errors import InputError
from ..options import AssessOptions, check_options, weights_for
from ..robot.model import RobotModel, check_robot
from ..terrain.dem import Terrain, check_terrain
from .evaluate import StateEvaluator
from . import geometry
from .continuity import smallest_wheel
from .heuristic import cost_to_go, free_nodes, node_rates, node_values
from .lattice import build_lattice
from .path import Path
from .search import astar, fans
from .smooth import shortcut
from .weights import check_weights

#: metres between lattice nodes that the default lattice aims at (a whole number of DEM cells)
DEFAULT_SPACING = 0.2
#: a forward move's length, in lattice spacings (default)
DEFAULT_STEP_SPACINGS = 4
#: most metres between the evaluated samples of a move (default): half a TALOS track
DEFAULT_SAMPLE_STEP = 0.25
#: default turns of the arcs and of the turns in place, degrees (rounded to whole headings)
ARC_TURNS_DEG = (15.0, 30.0)
SPIN_TURNS_DEG = (5.0, 15.0, 45.0)


def turns_in_headings(degrees, headings: int) -> tuple[int, ...]:
    """Whole headings (at least 1, below ``headings``, no repeats) nearest ``degrees``."""
    per = 360.0 / headings
    out = []
    for d in degrees:
        t = min(max(1, int(round(d / per))), headings - 1)
        if t not in out:
            out.append(t)
    return tuple(out)


#: the default greed of the search: a path at most twice as dear as the cheapest on the lattice (where
#: the heuristic is a lower bound, `tracktrav.plan.heuristic`), made straight again where straight is
#: cheaper by the shortcut pass (`tracktrav.plan.smooth`). On the stairs a weight of 1.5 solves 3,675
#: states, 2 solves 299 for the same path after the shortcuts (docs/planning.md, "Greed")
DEFAULT_HEURISTIC_WEIGHT = 2.0


def _check_point(value, name: str, with_yaw: bool | None) -> np.ndarray:
    """(x, y, yaw) of a start or goal given as a sequence; yaw NaN when absent and allowed."""
    try:
        items = list(value)
    except TypeError:
        raise InputError(f"{name} must be (x, y{', yaw' if with_yaw else '[, yaw]'}) in metres and radians, "
                         f"got {value!r}") from None
    allowed = (3,) if with_yaw else (2, 3)
    if len(items) not in allowed:
        raise InputError(f"{name} must have {' or '.join(map(str, allowed))} numbers (x, y"
                         f"{', yaw' if with_yaw else '[, yaw]'}), got {len(items)}")
    out = [check_finite_float(v, f"{name} {axis}") for v, axis in zip(items, ("x", "y", "yaw"))]
    if len(out) == 2:
        out.append(float("nan"))
    return np.array(out)


def _check_on_map(terrain: Terrain, point: np.ndarray, name: str) -> None:
    x_min, x_max, y_min, y_max = terrain.bounds
    if not terrain.contains(point[0], point[1]):
        raise InputError(f"{name} (x={point[0]:.3f}, y={point[1]:.3f}) is off the map: the terrain spans x in "
                         f"[{x_min:.2f}, {x_max:.2f}] m and y in [{y_min:.2f}, {y_max:.2f}] m")


def _where_free(terrain, robot, name, point, free_here: bool, margin: float) -> None:
    if free_here:
        return
    x_min, x_max, y_min, y_max = terrain.bounds
    inside = terrain.contains(point[0], point[1], margin)
    if not inside:
        raise InputError(f"{name} (x={point[0]:.3f}, y={point[1]:.3f}) is off the map for robot {robot.name!r}: "
                         f"it needs {margin:.2f} m of terrain around it, so x must lie in [{x_min + margin:.2f}, "
                         f"{x_max - margin:.2f}] m and y in [{y_min + margin:.2f}, {y_max - margin:.2f}] m")
    raise InputError(f"{name} (x={point[0]:.3f}, y={point[1]:.3f}) is on unknown terrain: NaN cells lie within the "
                     f"robot's reach ({margin:.2f} m); choose a point with known ground around it")


def _not_tall(terrain, name, point, tall, reason) -> None:
    i = int(np.clip(np.rint((point[1] - terrain.origin[1]) / terrain.resolution), 0, terrain.shape[0] - 1))
    j = int(np.clip(np.rint((point[0] - terrain.origin[0]) / terrain.resolution), 0, terrain.shape[1] - 1))
    if tall[i, j]:
        raise InputError(f"{name} (x={point[0]:.3f}, y={point[1]:.3f}) is not traversable: {reason}")


def plan(terrain: Terrain, robot: RobotModel, start, goal, *, method: str = "quasistatic", weights=None,
         headings: int = 72, cells: int | None = None, step: float | None = None, sample_step: float | None = None,
         arc_turns=None, spin_turns=None, reverse: bool = True,
         heuristic_weight: float = DEFAULT_HEURISTIC_WEIGHT,
         max_states: int = 200_000, options: AssessOptions | None = None, workers: int | None = None,
         a_limit: float = 1.0, smooth: bool = True, log=None) -> Path:
    """Plan a path for ``robot`` over ``terrain`` from ``start`` to ``goal``.

    Parameters
    ----------
    terrain : Terrain. robot : RobotModel.
    start : (x, y, yaw), metres and radians. goal : (x, y) or (x, y, yaw): without a yaw any heading
        at the goal will do; the path ends on the lattice node nearest the goal (within half a spacing)
        and, with a yaw, on the nearest heading (within half of 360 / ``headings`` degrees).
    method : ``"quasistatic"`` (default) or ``"physics"`` (MuJoCo; slow, for small problems).
    weights : `PlanWeights` or a dict of its fields (G, O, A, reverse, turn); see `tracktrav.plan.weights`.
    headings : headings of the lattice (72: every 5 degrees).
    cells : DEM cells between lattice nodes (default: the nearest to 0.2 m, at least 1).
    step : metres of a forward move (default 4 spacings). sample_step : most metres between the
        evaluated states of a move (default 0.25).
    arc_turns, spin_turns : headings turned by the arcs and the turns in place (`tracktrav.plan.lattice`);
        default: the nearest to `ARC_TURNS_DEG` and `SPIN_TURNS_DEG` (3, 6 and 1, 3, 9 at 72 headings).
    reverse : allow driving backward. heuristic_weight : >= 1; 1 gives the cheapest path on the
        lattice, more a faster, greedier search whose path costs at most that factor more (default 2).
    max_states : most states the stabiliser solves before the search gives up.
    options : AssessOptions of the stabiliser. workers : processes of a physics batch.
    a_limit : in (0, 1]: a state with A at or above it is not traversable (1: tipping over, the
        issue's limit; less keeps a margin where the stabilisers disagree near tipping).
    smooth : after the search, replace stretches of the path by straight runs where they are cheaper
        (`tracktrav.plan.smooth`; the cost never rises).
    log : callable taking one line of text, for progress notes (None: silent).

    Returns
    -------
    Path. ``found`` is False (with ``reason`` and the ``explored`` nodes) when no path exists on the
    lattice or the search hit ``max_states``.

    Raises
    ------
    InputError
        A start or goal off the map or on unknown terrain; a start (or a goal with a yaw) whose state
        is not a traversable rest, or a goal with no traversable heading; bad weights (negative ones
        included), lattice settings or method.
    """
    timings = {}
    t0 = time.perf_counter()
    options, w, start, goal, heuristic_weight, a_limit = _check_arguments(
        terrain, robot, method, options, weights, start, goal, heuristic_weight, max_states, smooth, a_limit)
    lattice, step, sample_step, arc_turns, spin_turns = _lattice(terrain, start, cells, headings, step, sample_step,
                                                                 arc_turns, spin_turns, reverse)
    timings["lattice"] = _ms(t0)

    t1 = time.perf_counter()
    ends, passable, tall, tall_reason, h = _passable_and_heuristic(terrain, robot, lattice, start, goal, w, options)
    (i0, j0), (gi, gj) = ends
    timings["heuristic"] = _ms(t1)

    t2 = time.perf_counter()
    evaluator = StateEvaluator(terrain, robot, method, options, w, lattice.first, lattice.yaw0, headings, workers,
                               a_limit, tall, tall_reason)
    goal_k = _check_ends(evaluator, lattice, start, goal, (gi, gj), headings)
    timings["checks"] = _ms(t2)

    solver_before = evaluator.solver_ms
    continuity = {"wheel": smallest_wheel(robot), "d_min": terrain.resolution / 2}
    fan_list = fans(lattice, w, robot.reach)
    result = astar(lattice, evaluator, fan_list, (i0, j0, 0), (gi, gj), goal_k, passable, h,
                   heuristic_weight=heuristic_weight, max_states=max_states, continuity=continuity)
    timings["search"] = result.wall_ms
    timings["solver"] = evaluator.solver_ms - solver_before
    searched_cost = result.cost
    if smooth and result.found:
        t_s = time.perf_counter()
        result.edges, result.cost = shortcut(lattice, evaluator, fan_list, result.edges, goal_k is None, continuity,
                                               passable)
        timings["smooth"] = _ms(t_s)

    t3 = time.perf_counter()
    path = _path_from(result, lattice, evaluator, robot, method, start, goal, w, result.found)
    timings["path"] = _ms(t3)
    timings["total"] = _ms(t0)
    path.lattice = {"spacing": lattice.spacing, "cells": lattice.cells, "headings": headings, "step": float(step),
                    "sample_step": float(sample_step), "arc_turns": list(arc_turns), "spin_turns": list(spin_turns),
                    "reverse": bool(reverse), "heuristic_weight": heuristic_weight, "a_limit": a_limit,
                    "smooth": bool(smooth),
                    "shape": list(lattice.shape)}
    path.stats = {"states_evaluated": evaluator.evaluated, "cache_hits": evaluator.hits, "batches": evaluator.batches,
                  "expanded": int(len(result.expanded)), "pushed": int(result.pushes),
                  "searched_cost": float(searched_cost),
                  # one time unit in every result: ms; "seconds" is the deprecated copy, for one release
                  "timings_ms": {k: float(v) for k, v in timings.items()},
                  "seconds": {k: float(v) / 1e3 for k, v in timings.items()}}
    if log is not None:
        log(stats_line(path))
    return path


def _ms(t0: float) -> float:
    """Milliseconds since ``t0`` (a `time.perf_counter` reading)."""
    return 1e3 * (time.perf_counter() - t0)


def _lattice(terrain, start, cells, headings, step, sample_step, arc_turns, spin_turns, reverse):
    """`plan`'s lattice, its defaults filled in: (lattice, step, sample_step, arc_turns, spin_turns)."""
    if cells is None:
        cells = max(1, int(round(DEFAULT_SPACING / terrain.resolution)))
    spacing = cells * terrain.resolution if isinstance(cells, (int, np.integer)) else float("nan")
    step = DEFAULT_STEP_SPACINGS * spacing if step is None else step
    sample_step = DEFAULT_SAMPLE_STEP if sample_step is None else sample_step
    if isinstance(headings, (int, np.integer)) and not isinstance(headings, bool) and headings >= 4:
        arc_turns = turns_in_headings(ARC_TURNS_DEG, headings) if arc_turns is None else arc_turns
        spin_turns = turns_in_headings(SPIN_TURNS_DEG, headings) if spin_turns is None else spin_turns
    lattice = build_lattice(terrain, start, cells=cells, n_yaw=headings, step=step, sample_step=sample_step,
                            arc_turns=arc_turns, spin_turns=spin_turns, reverse=reverse)
    return lattice, step, sample_step, arc_turns, spin_turns


def _check_arguments(terrain, robot, method, options, weights, start, goal, heuristic_weight, max_states, smooth,
                     a_limit):
    """`plan`'s arguments checked before any work: (options, weights, start, goal, heuristic_weight,
    a_limit) as `plan` uses them; `InputError` naming the first bad one."""
    check_terrain(terrain)
    check_robot(robot)
    check_method(method)
    options = check_options(options)
    w = check_weights(weights)
    start = _check_point(start, "start", True)
    goal = _check_point(goal, "goal", False)
    heuristic_weight = check_finite_float(heuristic_weight, "heuristic_weight")
    if heuristic_weight < 1.0:
        raise InputError(f"heuristic_weight must be >= 1 (1: cheapest path), got {heuristic_weight:g}")
    if isinstance(max_states, bool) or not isinstance(max_states, (int, np.integer)) or max_states < 1:
        raise InputError(f"max_states must be a whole number >= 1, got {max_states!r}")
    if not isinstance(smooth, (bool, np.bool_)):
        raise InputError(f"smooth must be True or False, got {smooth!r}")
    a_limit = check_finite_float(a_limit, "a_limit")
    if not 0 < a_limit <= 1:
        raise InputError(f"a_limit must lie in (0, 1] (1: the robot tips over), got {a_limit:g}")
    _check_on_map(terrain, start, "start")
    _check_on_map(terrain, goal, "goal")
    return options, w, start, goal, heuristic_weight, a_limit


def _passable_and_heuristic(terrain, robot, lattice, start, goal, w, options):
    """The lattice's passable nodes and the search's cost-to-go, after checking that the start and
    goal nodes are free and not on a tall face.

    Returns ((i0, j0) start node, (gi, gj) goal node), passable (rows, cols) bool, tall (DEM rows,
    cols) bool with its reason, and h (rows, cols) cost-to-go."""
    free = free_nodes(terrain, lattice, robot.reach)
    margin = robot.reach + math.sqrt(2.0) * terrain.resolution
    i0, j0 = lattice.nearest(start[0], start[1])
    _where_free(terrain, robot, "start", start, bool(free[i0, j0]), margin)
    gi, gj = lattice.nearest(goal[0], goal[1])
    if not lattice.inside(gi, gj):
        raise InputError(f"goal (x={goal[0]:.3f}, y={goal[1]:.3f}) is off the lattice of the map")
    _where_free(terrain, robot, "goal", goal, bool(free[gi, gj]), margin)
    tall = geometry.tall_cells(terrain, robot)
    tall_reason = (f"a face taller than the robot's step limit ({geometry.step_limit(robot):.2f} m) lies within "
                   f"{geometry.inner_radius(robot):.2f} m of the base")
    _not_tall(terrain, "start", start, tall, tall_reason)
    _not_tall(terrain, "goal", np.array([*lattice.xy(gi, gj), 0.0]), tall, tall_reason)
    passable = free & ~node_values(terrain, lattice, tall)
    rates = node_rates(terrain, lattice, geometry.rate_bounds(terrain, robot, w, weights_for(robot, options)))
    h = cost_to_go(lattice, passable, rates, (gi, gj))
    return ((i0, j0), (gi, gj)), passable, tall, tall_reason, h


def _check_ends(evaluator, lattice, start, goal, goal_node, headings):
    """Refuse a start that is not a traversable rest, or a goal with none at its heading (at any
    heading when it has no yaw); returns the goal's heading index (None: any)."""
    row = int(evaluator.rows(start[None])[0])
    if not evaluator.traversable[row]:
        raise InputError(f"start (x={start[0]:.3f}, y={start[1]:.3f}, yaw={math.degrees(start[2]):.1f} deg) is not a "
                         f"traversable rest: {evaluator.status[row]}"
                         f"{': ' + evaluator.reason[row] if evaluator.reason[row] else ''}")
    gx, gy = lattice.xy(*goal_node)
    goal_k = None if math.isnan(goal[2]) else lattice.nearest_heading(goal[2])
    ks = np.arange(headings) if goal_k is None else np.array([goal_k])
    goal_states = np.column_stack([np.full(len(ks), gx), np.full(len(ks), gy), lattice.heading(ks)])
    goal_rows = evaluator.rows(goal_states)
    if not evaluator.traversable[goal_rows].any():
        r = int(goal_rows[0])
        what = (f"goal (x={gx:.3f}, y={gy:.3f}, yaw={math.degrees(goal_states[0, 2]):.1f} deg) is not a traversable "
                f"rest: {evaluator.status[r]}{': ' + evaluator.reason[r] if evaluator.reason[r] else ''}")
        if goal_k is None:
            what = (f"goal (x={gx:.3f}, y={gy:.3f}) has no traversable rest at any of {headings} headings "
                    f"(at {math.degrees(goal_states[0, 2]):.0f} deg: {evaluator.status[r]})")
        raise InputError(what)
    return goal_k


def stats_line(path: Path) -> str:
    """One line: states evaluated, cache hits, nodes expanded and milliseconds per stage."""
    st = path.stats
    stages = ", ".join(f"{k} {v:.0f}" for k, v in st["timings_ms"].items())
    return (f"{st['states_evaluated']} states evaluated in {st['batches']} batches, {st['cache_hits']} cache hits, "
            f"{st['expanded']} nodes expanded; ms: {stages}")


def _path_from(result, lattice, evaluator: StateEvaluator, robot, method, start, goal, w, found) -> Path:
    rows, cols = lattice.shape
    n = lattice.n_yaw
    fan_moves = lattice.primitives
    states = [start]
    reverse = [False]
    kinds = ["start"]
    driven = [0.0]
    for node, m in result.edges:
        k = node % n
        j = (node // n) % cols
        i = node // (n * cols)
        x, y = lattice.xy(i, j)
        prim = fan_moves[k][m]
        for off in prim.offsets:
            states.append(np.array([x + off[0], y + off[1], off[2]]))
            reverse.append(prim.reverse)
            kinds.append(prim.kind)
        driven.extend(prim.ds.tolist())
    states = np.array(states) if found else np.zeros((0, 3))
    if found:
        keys = evaluator.keys(states)
        idx = np.array([evaluator.cache[k] for k in keys], np.int64)
        s = np.cumsum(driven)
    else:
        idx = np.zeros(0, np.int64)
        s = np.zeros(0)
        reverse, kinds = [], []
    ex = result.expanded
    ei, ej = ex // (n * cols), (ex // n) % cols
    explored = np.column_stack(lattice.xy(ei, ej)) if len(ex) else np.zeros((0, 2))
    return Path(found=found, reason=result.reason, method=method, robot=robot.name, start=start, goal=goal,
                states=states, pose=evaluator.pose[idx], flipper_names=tuple(f.name for f in robot.flippers),
                flipper_angles=evaluator.flipper_angles[idx], bogie_angles=evaluator.bogie_angles[idx], G=evaluator.G[idx],
                O=evaluator.O[idx], A=evaluator.A[idx], status=[evaluator.status[r] for r in idx], s=s,
                reverse=np.array(reverse, bool), moves=kinds, cost=result.cost, weights=w.as_dict(), lattice={},
                explored=explored)
