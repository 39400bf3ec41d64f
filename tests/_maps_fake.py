"""A stand-in for `assess_many` used ONLY to unit-test the maps layer's grid and aggregation code.

It answers analytically from the terrain's local gradient at (x, y): pitch = -atan(slope along the
heading), roll = atan(slope to the left), G = 0.05 + 0.01 * |z|, O by eq. (2) with unit weights and
no drift, A = 0.1 + |roll| + |pitch|, flipper i at 0.1 * i rad. States off the map or with an unknown
(NaN) cell within the robot's reach are invalid with a reason, as the contract says.
"""

from __future__ import annotations

import numpy as np

from tracktrav.maps.grid import margin_cells
from tracktrav.options import AssessOptions
from tracktrav.result import BatchAssessment

REASON_NAN = "unknown terrain (NaN) under the robot"
REASON_OFF = "off the map"


def fake_assess_many(terrain, robot, states, *, method, options=None, workers=None, calls=None):
    options = AssessOptions() if options is None else options
    states = np.asarray(states, dtype=float).reshape(-1, 3)
    if calls is not None:
        calls.append(len(states))
    b = BatchAssessment.empty(method, states, [f.name for f in robot.flippers], len(robot.bogie_tracks),
                              drift_modelled=method == "physics")
    x, y, yaw = states.T
    half = margin_cells(terrain, robot, options) * terrain.resolution
    inside = terrain.contains(x, y, margin=half - 1e-9)
    # unknown cells within the reach: test a ring of points plus the centre
    known = np.isfinite(terrain.height_at(x, y))
    for a in np.linspace(0, 2 * np.pi, 24, endpoint=False):
        for rad in (0.25 * robot.reach, 0.5 * robot.reach, robot.reach):
            known &= np.isfinite(terrain.height_at(x + rad * np.cos(a), y + rad * np.sin(a)))
    ok = inside & known
    gx, gy = terrain.gradient_at(x, y)
    along = gx * np.cos(yaw) + gy * np.sin(yaw)
    left = -gx * np.sin(yaw) + gy * np.cos(yaw)
    pitch = -np.arctan(along)
    roll = np.arctan(left)
    z = terrain.height_at(x, y)
    vals = {"x": x, "y": y, "yaw": yaw, "z": z, "roll": roll, "pitch": pitch, "dx": 0 * x, "dy": 0 * x,
            "dyaw": 0 * x, "G": 0.05 + 0.01 * np.abs(z), "O": ((1 - np.cos(roll)) + (1 - np.cos(pitch))) / 3,
            "A": 0.1 + np.abs(roll) + np.abs(pitch)}
    for name, v in vals.items():
        getattr(b, name)[:] = np.where(ok, v, np.nan)
    for i in range(robot.n_flippers):
        b.flipper_angles[:, i] = np.where(ok, 0.1 * i, np.nan)
    b.valid[:] = ok
    tipped = ok & (vals["A"] > 1.0)  # as the pipeline names them
    b.status = ["tipped_over" if t else ("rest" if o else "invalid") for o, t in zip(ok, tipped)]
    b.reason = ["tipped over: A > 1" if t else ("" if o else (REASON_OFF if not ins else REASON_NAN))
                for o, t, ins in zip(ok, tipped, inside)]
    return b


def install(monkeypatch, calls=None, fail_after=None):
    """Route the maps layer's batches (its modules' `assess_many`) to `fake_assess_many`;
    optionally raise KeyboardInterrupt on call number ``fail_after`` (0-based) to simulate Ctrl-C."""
    from tracktrav.maps import arcs, costmap, site

    counter = {"n": 0}

    def run(terrain, robot, states, *, method, options, workers):
        if fail_after is not None and counter["n"] >= fail_after:
            raise KeyboardInterrupt
        counter["n"] += 1
        return fake_assess_many(terrain, robot, states, method=method, options=options, workers=workers,
                                calls=calls)

    for module in (arcs, costmap, site):
        monkeypatch.setattr(module, "assess_many", run)
