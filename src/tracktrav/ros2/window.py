"""The node's rolling cost map: a square window of map cells that follows the robot, solved incrementally.

The window holds ``n x n`` map cells (``stride`` terrain cells apart) and every yaw of each. Its
cells lie on the global lattice of map cells (centres at whole multiples of ``stride *
resolution``), so a move of the window shifts whole cells. A state needs the terrain within
``half`` cells of its own cell (`maps.grid.margin_cells`: the robot's reach + the patch margin),
its *footprint neighbourhood*. A stored state is solved again only when

- its cell entered the window (a move), or
- a height changed within its footprint neighbourhood (a new cloud, `WorldDem.merge`);

every other state keeps its stored answer, bit for bit.

With ``ring > 0`` the node stores ``ring`` more cells on every side than it publishes and solves
them while it has nothing else to do (`RollingCostMap.solve_ahead`), nearest first: a move of up to
``ring`` cells then finds its new cells solved. Those are solved on a wider terrain than the
window's, whose different origin can change the last bit of a float (2e-16 in A was seen), so
``ring = 0`` (the default) is the setting whose map equals `tracktrav map` bit for bit.

The terrain a solve runs on is the window's *padded terrain*: the window's cells plus ``half``
terrain cells on every side, cut from the world. `tracktrav map` on that terrain (saved by the
node's ``record_dir``) assesses exactly the window's cells (they are where the robot fits), so the
published map equals the offline one cell for cell; the padding's map cells are unknown (-1).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .._checks import check_memory
from .._deprecated import renamed_field
from ..maps.costmap import COST_LAYERS, POSE_LAYERS, REASON_NO_FIT, REASON_VALID, CostMap, flipper_layer, layer_names
from ..maps.grid import map_grid, margin_cells, yaw_headings
from ..options import AssessOptions
from ..pipeline import assess_many
from ..robot.model import RobotModel
from ..status import Status
from ..terrain.dem import Terrain
from .world import WorldDem, lattice_index


@dataclass(frozen=True)
class Window:
    """Where the window is: its first map cell on the global lattice and its padded terrain.

    Attributes
    ----------
    g0 : (gi, gj), global map-cell index (row along y, column along x) of window cell (0, 0).
    n : map cells a side. stride : terrain cells per map cell. half : terrain cells of footprint
    neighbourhood. pad : map cells of padding before the window (ceil(half / stride)).
    """

    g0: tuple[int, int]
    n: int
    stride: int
    half: int

    @property
    def pad(self) -> int:
        return -(-self.half // self.stride)

    @property
    def terrain_start(self) -> tuple[int, int]:
        """Global terrain index of the padded terrain's cell [0, 0]."""
        s = self.stride
        return s * (self.g0[0] - self.pad), s * (self.g0[1] - self.pad)

    @property
    def terrain_shape(self) -> tuple[int, int]:
        """(rows, cols) of the padded terrain: the last window cell's footprint ends at its last cell."""
        side = self.stride * (self.pad + self.n - 1) + self.half + 1
        return side, side

    def cell_terrain_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Global terrain (row, col) index of every window row and column, each (n,)."""
        k = np.arange(self.n)
        return self.stride * (self.g0[0] + k), self.stride * (self.g0[1] + k)


def window_at(x: float, y: float, n: int, stride: int, half: int, resolution: float) -> Window:
    """The window of ``n x n`` map cells centred (to a map cell) on world (x, y), metres."""
    cell = stride * resolution
    return Window((lattice_index(y, cell) - n // 2, lattice_index(x, cell) - n // 2), n, stride, half)


def _shift(values: np.ndarray, di: int, dj: int, fill) -> np.ndarray:
    """``values[..., i, j]`` moved so the cell that was at (i + di, j + dj) is now at (i, j); ``fill`` elsewhere."""
    out = np.full_like(values, fill)
    rows, cols = values.shape[-2:]
    a0, a1 = max(0, -di), min(rows, rows - di)
    b0, b1 = max(0, -dj), min(cols, cols - dj)
    if a1 > a0 and b1 > b0:
        out[..., a0:a1, b0:b1] = values[..., a0 + di:a1 + di, b0 + dj:b1 + dj]
    return out


@dataclass
class SolveReport:
    """What one `RollingCostMap.update` did."""

    states: int  # states solved
    cells_entered: int  # map cells that entered the window (a move)
    cells_changed: int  # map cells whose footprint neighbourhood changed (clouds), not entered
    wall_ms: float  # the solve's wall time, ms (``seconds``: its deprecated alias in s, for one release)
    status_counts: dict  # status -> number among the solved states


renamed_field(SolveReport, "seconds", "wall_ms", "one time unit: milliseconds", scale=1e-3)


class RollingCostMap:
    """Stored states of the window, solved again only where needed (module docstring).

    Parameters
    ----------
    robot : `RobotModel`. resolution : terrain metres per cell. stride : terrain cells per map cell.
    n : map cells a side. yaws : headings. method : quasistatic or physics. options : `AssessOptions`.
    """

    def __init__(self, robot: RobotModel, resolution: float, stride: int, n: int, yaws: int, method: str,
                 options: AssessOptions | None = None, ring: int = 0):
        self.robot = robot
        self.resolution = float(resolution)
        self.stride = int(stride)
        self.n = int(n)
        self.ring = int(ring)
        self.size = self.n + 2 * self.ring  # stored cells a side
        self.yaws = yaw_headings(yaws)
        self.method = method
        self.options = AssessOptions() if options is None else options
        probe = Terrain(np.zeros((2, 2)), self.resolution, np.zeros(2))
        self.half = margin_cells(probe, robot, self.options)
        self.names = layer_names(f.name for f in robot.flippers)
        shape = (len(self.yaws), self.size, self.size)
        # the stored layers, and the batch of states and results of a full solve, float64
        check_memory(np.prod(shape) * (len(self.names) + 4) * 8 * 2, f"a rolling window of {self.size} x "
                     f"{self.size} cells x {len(self.yaws)} yaws", "use a smaller window_size or prefetch, a "
                     "larger stride or fewer yaws")
        self.layers = {name: np.full(shape, np.nan) for name in self.names}
        self.valid = np.zeros(shape, bool)
        self.reason_code = np.zeros(shape, np.int16)
        self.reasons = [REASON_VALID, REASON_NO_FIT]
        self.solved = np.zeros((self.size, self.size), bool)
        self.window: Window | None = None  # the stored cells (the published window and the ring)
        self.terrain: Terrain | None = None  # the padded terrain of the stored cells, cut by the last `prepare`

    # ------------------------------------------------------------------ bookkeeping
    @property
    def view(self) -> Window:
        """The published window: the stored cells less the ring."""
        w = self.window
        return Window((w.g0[0] + self.ring, w.g0[1] + self.ring), self.n, self.stride, self.half)

    def move_to(self, x: float, y: float) -> int:
        """Centre the window on world (x, y); returns the stored cells that entered."""
        new = window_at(x, y, self.size, self.stride, self.half, self.resolution)
        old = self.window
        self.window = new
        if old is None:
            return int((~self.solved).sum())
        di, dj = new.g0[0] - old.g0[0], new.g0[1] - old.g0[1]
        if di == 0 and dj == 0:
            return 0
        for name in self.names:
            self.layers[name] = _shift(self.layers[name], di, dj, np.nan)
        self.valid = _shift(self.valid, di, dj, False)
        self.reason_code = _shift(self.reason_code, di, dj, 0)
        before = self.solved
        self.solved = _shift(self.solved, di, dj, False)
        return int(self.solved.size - _shift(np.ones_like(before), di, dj, False).sum())

    def invalidate(self, changed: np.ndarray, start: tuple[int, int]) -> int:
        """Mark unsolved every window cell whose footprint neighbourhood holds a changed terrain cell.

        Parameters
        ----------
        changed : ndarray (rows, cols) bool, terrain cells whose height changed. start : (i0, j0),
            its global terrain index.

        Returns
        -------
        The solved window cells this marked unsolved.
        """
        if self.window is None or not changed.any():
            return 0
        h = self.half
        # a changed cell reaches every state within `half` cells of it: a square dilation
        grown = ndimage.binary_dilation(np.pad(changed, h), structure=np.ones((2 * h + 1, 2 * h + 1), bool))
        ti, tj = self.window.cell_terrain_index()
        ri, rj = ti - (start[0] - h), tj - (start[1] - h)
        inside_i = (ri >= 0) & (ri < grown.shape[0])
        inside_j = (rj >= 0) & (rj < grown.shape[1])
        hit = np.zeros((self.size, self.size), bool)
        sub = grown[np.ix_(ri[inside_i], rj[inside_j])]
        hit[np.ix_(inside_i, inside_j)] = sub
        newly = hit & self.solved
        self.solved &= ~hit
        return int(newly.sum())

    # ------------------------------------------------------------------ solving
    def update(self, world: WorldDem, x: float, y: float, changes=()) -> SolveReport:
        """Move the window to (x, y), apply the terrain ``changes`` [(changed, start), ...] and solve
        the states that need it, on the padded terrain cut from ``world`` (`prepare`, then `solve`)."""
        return self.solve(*self.prepare(world, x, y, changes))

    def prepare(self, world: WorldDem, x: float, y: float, changes=()) -> tuple[int, int]:
        """The part of `update` that reads ``world``: move, invalidate, cut the padded terrain.
        Returns (cells entered, cells changed) for `solve`."""
        entered = self.move_to(x, y)
        changed = sum(self.invalidate(c, s) for c, s in changes)
        w = self.window
        self.terrain = world.crop(*w.terrain_start, *w.terrain_shape)
        return entered, changed

    def solve(self, entered: int = 0, changed: int = 0) -> SolveReport:
        """Solve the unsolved states of the published window on the terrain `prepare` cut."""
        todo = ~self.solved
        inner = np.zeros_like(todo)
        r = self.ring
        inner[r:r + self.n, r:r + self.n] = True
        return self._solve_cells(*np.nonzero(todo & inner), entered, changed)

    def unsolved(self) -> int:
        """Stored cells not solved yet (the ring's, after `solve`)."""
        return int((~self.solved).sum())

    def solve_ahead(self, max_states: int) -> SolveReport:
        """Solve up to ``max_states`` (whole cells, at least one) of the unsolved stored cells, nearest the
        centre first, on the terrain of the last `prepare` (a later change invalidates them as any other)."""
        rows, cols = np.nonzero(~self.solved)
        c = (self.size - 1) / 2
        order = np.argsort(np.maximum(np.abs(rows - c), np.abs(cols - c)), kind="stable")
        keep = order[:max(1, max_states // len(self.yaws))]
        return self._solve_cells(rows[keep], cols[keep], 0, 0)

    def _solve_cells(self, rows: np.ndarray, cols: np.ndarray, entered: int, changed: int) -> SolveReport:
        w = self.window
        grid = map_grid(self.terrain, self.robot, self.stride, self.options)
        # the padded terrain puts the stored cells exactly where the robot fits (as `tracktrav map` finds them)
        assert grid.rows_fit == (w.pad, w.pad + w.n - 1) and grid.cols_fit == (w.pad, w.pad + w.n - 1), grid
        t0 = time.perf_counter()
        counts: dict = {}
        n_yaw = len(self.yaws)
        if len(rows):
            xs, ys = grid.xs()[w.pad + cols], grid.ys()[w.pad + rows]
            states = np.column_stack([np.repeat(xs, n_yaw), np.repeat(ys, n_yaw), np.tile(self.yaws, len(rows))])
            batch = assess_many(self.terrain, self.robot, states, method=self.method, options=self.options)
            self._store(batch, rows, cols)
            for s in batch.status:
                counts[s] = counts.get(s, 0) + 1
        self.solved[rows, cols] = True
        return SolveReport(states=len(rows) * n_yaw, cells_entered=entered, cells_changed=changed,
                           wall_ms=1e3 * (time.perf_counter() - t0), status_counts=counts)

    def _store(self, batch, rows: np.ndarray, cols: np.ndarray) -> None:
        """Copy a batch ordered (cell, yaw) into the (yaw, row, col) arrays (as `maps.costmap` stores a chunk)."""
        n_yaw = len(self.yaws)
        has = np.asarray(batch.valid, bool)
        ok = has & np.array([s == Status.REST for s in batch.status], dtype=bool)

        def put(target, values):
            target[:, rows, cols] = np.where(has, np.asarray(values, dtype=float), np.nan).reshape(-1, n_yaw).T

        for name in POSE_LAYERS + COST_LAYERS:
            put(self.layers[name], getattr(batch, name))
        angles = np.asarray(batch.flipper_angles, dtype=float).reshape(len(ok), -1)
        for i, f in enumerate(self.robot.flippers):
            put(self.layers[flipper_layer(f.name)], angles[:, i])
        self.valid[:, rows, cols] = ok.reshape(-1, n_yaw).T
        index = {r: i for i, r in enumerate(self.reasons)}
        codes = np.zeros(len(ok), np.int16)
        for i in np.flatnonzero(~ok):
            text = batch.reason[i] or "invalid"
            if text not in index:
                index[text] = len(self.reasons)
                self.reasons.append(text)
            codes[i] = index[text]
        self.reason_code[:, rows, cols] = codes.reshape(-1, n_yaw).T

    # ------------------------------------------------------------------ output
    def view_terrain(self) -> Terrain:
        """The published window's padded terrain (what `tracktrav map` would be run on), cut from the stored one."""
        v, (si, sj) = self.view, self.window.terrain_start
        (ti, tj), (rows, cols) = v.terrain_start, v.terrain_shape
        heights = self.terrain.heights[ti - si:ti - si + rows, tj - sj:tj - sj + cols]
        return Terrain(np.ascontiguousarray(heights), self.resolution,
                       np.array([tj * self.resolution, ti * self.resolution]))

    def costmap(self, yaw_index: int | None = None) -> CostMap:
        """The map over the published window's padded terrain (the window's cells; padding unassessed), as
        `cost_map` makes it. ``yaw_index`` keeps one heading only (a per-yaw grid)."""
        v, r = self.view, self.ring
        grid = map_grid(self.view_terrain(), self.robot, self.stride, self.options)
        keep = slice(None) if yaw_index is None else slice(yaw_index, yaw_index + 1)
        yaws = self.yaws[keep]
        shape = (len(yaws),) + grid.shape
        sl = (slice(None), slice(v.pad, v.pad + v.n), slice(v.pad, v.pad + v.n))
        src = (keep, slice(r, r + self.n), slice(r, r + self.n))
        layers = {}
        for name in self.names:
            full = np.full(shape, np.nan)
            full[sl] = self.layers[name][src]
            layers[name] = full
        valid = np.zeros(shape, bool)
        valid[sl] = self.valid[src]
        codes = np.ones(shape, np.int16)  # REASON_NO_FIT outside the window
        codes[sl] = self.reason_code[src]
        return CostMap(yaws=yaws, resolution=grid.resolution, origin=grid.origin, stride=grid.stride,
                       method=self.method, robot=self.robot.name, flipper_names=tuple(f.name for f in self.robot.flippers),
                       layers=layers, rest=valid, reason_code=codes, reasons=tuple(self.reasons), fits=grid.fits)

    def nbytes(self) -> int:
        return int(sum(v.nbytes for v in self.layers.values()) + self.valid.nbytes + self.reason_code.nbytes)
