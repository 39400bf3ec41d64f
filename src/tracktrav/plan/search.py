"""Lazy A* over the lattice's (i, j, k) nodes: a move is evaluated only when the search reaches for it.

Expanding a node puts each of its moves on the open list with an optimistic cost, its length (every
rate is at least 1, `tracktrav.plan.weights`), without evaluating anything. When such an entry is
popped, its move is evaluated, together with up to ``batch`` more unevaluated entries from the top of
the open list, in one call of the `StateEvaluator` (new states go to the stabiliser together); a move
is traversable when all its samples are and consecutive samples are continuous
(`tracktrav.plan.continuity`, refining where they jump), and its true cost (the trapezoid of the rates) puts its end
node back on the open list. Since the optimistic cost never exceeds the true one, the first path
popped at the goal is the cheapest on the lattice when ``heuristic_weight = 1`` (up to the
heuristic's caveat in `tracktrav.plan.heuristic`), as with plain A*, while moves the search never
needs are never evaluated. The priority is ``g + heuristic_weight * h`` (ties to the larger g);
above 1 the search is greedier and the path at most that factor dearer than the cheapest.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass

import numpy as np

from .._deprecated import renamed_field
from .continuity import continuous
from .evaluate import StateEvaluator
from .lattice import Lattice
from .weights import PlanWeights


@dataclass(frozen=True)
class Fan:
    """Every move from one heading as flat arrays (P moves, S samples in all)."""

    offsets: np.ndarray  # (S, 3) dx, dy, yaw
    starts: np.ndarray  # (P,) first sample of each move
    counts: np.ndarray  # (P,)
    effective: np.ndarray  # (S,) metres of cost per unit rate of each segment (driven, reversed, turned)
    span: np.ndarray  # (S,) most metres any point of the robot moves over each segment (ds + reach |dyaw|)
    di: np.ndarray
    dj: np.ndarray
    dk: np.ndarray  # (P,) signed headings turned


def fans(lattice: Lattice, weights: PlanWeights, reach: float = 0.0) -> list[Fan]:
    """One `Fan` per heading of ``lattice``; ``reach`` (metres) is the robot's (`Fan.span`)."""
    out = []
    for prims in lattice.primitives:
        counts = np.array([len(p.offsets) for p in prims])
        eff = []
        for p in prims:
            factor = weights.reverse if p.reverse else 1.0
            eff.append(p.ds * factor + (weights.turn * p.dyaw if p.kind == "spin" else 0.0))
        out.append(Fan(offsets=np.concatenate([p.offsets for p in prims]),
                       starts=np.concatenate([[0], np.cumsum(counts)[:-1]]), counts=counts,
                       effective=np.concatenate(eff),
                       span=np.concatenate([p.ds + reach * p.dyaw for p in prims]), di=np.array([p.di for p in prims]),
                       dj=np.array([p.dj for p in prims]), dk=np.array([p.dk for p in prims])))
    return out


@dataclass
class SearchResult:
    """The outcome of `astar`.

    Attributes
    ----------
    found : bool. reason : why not ("" when found).
    edges : [(node, move index)] from the start to the goal: the move taken out of each node.
    cost : the path's cost.
    expanded : ndarray (E,) of expanded node ids. pushes : nodes put on the open list.
    wall_ms : wall time of the search, ms (the stabiliser's share is the evaluator's ``solver_ms``);
        ``seconds`` is its deprecated alias in seconds, for one release.
    """

    found: bool
    reason: str
    edges: list
    cost: float
    expanded: np.ndarray
    pushes: int
    wall_ms: float


renamed_field(SearchResult, "seconds", "wall_ms", "one time unit: milliseconds", scale=1e-3)


def _evaluate(lattice, evaluator, fan_list, entries, row_of, continuity):
    """True costs of moves ``entries`` = [(node, move)], evaluated in one batch: (ok (E,), cost (E,), end rows (E,)).

    ``row_of`` maps a node to its state's row; ``continuity`` (dict of `continuity.continuous`'s
    keywords, or None to skip the check) refines or refuses moves whose consecutive rests jump.
    """
    rows, cols = lattice.shape
    n = lattice.n_yaw
    picks, efforts, spans, counts, first_row = [], [], [], [], []
    for node, m in entries:
        fan = fan_list[node % n]
        a, c = int(fan.starts[m]), int(fan.counts[m])
        x, y = lattice.xy(node // (n * cols), (node // n) % cols)
        picks.append(fan.offsets[a:a + c] + np.array([x, y, 0.0]))
        efforts.append(fan.effective[a:a + c])
        spans.append(fan.span[a:a + c])
        counts.append(c)
        first_row.append(row_of[node])
    counts = np.array(counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    states = np.concatenate(picks)
    found = evaluator.rows(states)
    prev = np.empty_like(found)
    prev[1:] = found[:-1]
    prev[starts] = first_row
    ok = evaluator.traversable[found] & evaluator.traversable[prev]
    if continuity is not None and ok.any():
        both = np.flatnonzero(ok)
        ok[both] = continuous(evaluator, prev[both], found[both], np.concatenate(spans)[both], **continuity)
    rate = evaluator.rate[found]
    with np.errstate(invalid="ignore"):
        seg = np.where(ok, np.concatenate(efforts) * (evaluator.rate[prev] + rate) / 2, np.inf)
    return np.logical_and.reduceat(ok, starts), np.add.reduceat(seg, starts), found[starts + counts - 1]


def astar(lattice: Lattice, evaluator: StateEvaluator, fan_list: list[Fan], start: tuple[int, int, int],
          goal_ij: tuple[int, int], goal_k: int | None, free: np.ndarray, h: np.ndarray, *,
          heuristic_weight: float = 1.0, max_states: int = 200_000, batch: int = 8,
          continuity: dict | None = None) -> SearchResult:
    """Search from node ``start`` = (i, j, k) to ``goal_ij`` (and heading ``goal_k`` unless None).

    Parameters
    ----------
    free : (rows, cols) bool: nodes a state may lie on. h : (rows, cols), `heuristic.cost_to_go`.
    max_states : stop (no path) once the evaluator has solved this many states.
    batch : most moves evaluated in one call of the evaluator.
    continuity : keywords of `tracktrav.plan.continuity.continuous` (``wheel``, ``d_min``); None: no check.
    """
    t0 = time.perf_counter()
    rows, cols = lattice.shape
    n = lattice.n_yaw
    size = rows * cols * n
    g = np.full(size, np.inf)  # true costs (through evaluated moves)
    parent = np.full(size, -1, np.int64)
    via = np.full(size, -1, np.int16)
    closed = np.zeros(size, bool)
    i0, j0, k0 = start
    s0 = (i0 * cols + j0) * n + k0
    g[s0] = 0.0
    start_row = int(evaluator.rows(np.array([[*lattice.xy(i0, j0), lattice.heading(k0)]]))[0])
    row_of = {s0: start_row}
    hw = heuristic_weight
    # entries: (f, -g, node, parent, move); move -1: g is the node's true cost, else an unevaluated
    # move out of parent whose g is optimistic
    open_list = [(hw * h[i0, j0], -0.0, s0, -1, -1)]
    expanded = []
    pushes = 1
    gi, gj = goal_ij
    lengths = [np.add.reduceat(f.effective, f.starts) for f in fan_list]
    while open_list:
        f, neg_g, s, src, m = heapq.heappop(open_list)
        if m >= 0:
            # an unevaluated move: evaluate it with the next unevaluated entries on top of the heap
            entries = [(src, m, s)]
            while open_list and len(entries) < batch and open_list[0][4] >= 0:
                _, _, s2, src2, m2 = heapq.heappop(open_list)
                if not closed[s2]:
                    entries.append((src2, m2, s2))
            entries = [e for e in entries if not closed[e[2]]]
            if not entries:
                continue
            ok, cost, end_rows = _evaluate(lattice, evaluator, fan_list, [(a, b) for a, b, _ in entries], row_of,
                                           continuity)
            for (a, b, t), good, c, r_end in zip(entries, ok.tolist(), cost.tolist(), end_rows.tolist()):
                new_g = g[a] + c
                if good and new_g < g[t]:
                    g[t] = new_g
                    parent[t] = a
                    via[t] = b
                    row_of[t] = r_end
                    ti, tj = t // (n * cols), (t // n) % cols
                    heapq.heappush(open_list, (new_g + hw * h[ti, tj], -new_g, t, -1, -1))
                    pushes += 1
            if evaluator.evaluated >= max_states:
                break
            continue
        if closed[s] or -neg_g > g[s]:
            continue
        closed[s] = True
        k = s % n
        j = (s // n) % cols
        i = s // (n * cols)
        if i == gi and j == gj and (goal_k is None or k == goal_k):
            edges = []
            node = s
            while parent[node] >= 0:
                edges.append((int(parent[node]), int(via[node])))
                node = int(parent[node])
            return SearchResult(True, "", edges[::-1], float(g[s]), np.array(expanded, np.int64), pushes,
                                1e3 * (time.perf_counter() - t0))
        expanded.append(s)
        fan = fan_list[k]
        ti, tj = i + fan.di, j + fan.dj
        tk = (k + fan.dk) % n
        inside = (ti >= 0) & (ti < rows) & (tj >= 0) & (tj < cols)
        tic, tjc = np.where(inside, ti, 0), np.where(inside, tj, 0)
        target = (tic * cols + tjc) * n + tk
        h_t = h[tic, tjc]
        g_opt = g[s] + lengths[k]
        keep = inside & free[tic, tjc] & np.isfinite(h_t) & ~closed[target] & (g_opt < g[target])
        for mv in np.flatnonzero(keep).tolist():
            heapq.heappush(open_list, (g_opt[mv] + hw * h_t[mv], -g_opt[mv], int(target[mv]), s, mv))
            pushes += 1
    limit = evaluator.evaluated >= max_states
    if not np.isfinite(h[i0, j0]):
        reason = ("no stretch of known terrain joins the start to the goal: unknown cells, the map's edge or "
                  "rises taller than the robot's step limit separate them at every heading")
    elif limit:
        reason = f"search stopped after {evaluator.evaluated} evaluated states (the limit is {max_states})"
    else:
        reason = "every state reachable from the start was explored without reaching the goal"
    return SearchResult(False, reason, [], float("inf"), np.array(expanded, np.int64), pushes,
                        1e3 * (time.perf_counter() - t0))
