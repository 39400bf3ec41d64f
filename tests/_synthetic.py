"""A closed-form stand-in of `tracktrav.assess` for testing and benchmarking the learning machinery.

It is not a model of any robot: the chassis lies on the best-fit plane of the window under it
(pitch = -atan(tan(slope) cos(h)), roll = -atan(tan(slope) sin(h)), h the heading relative to the
slope direction), and the "costs" are fixed smooth functions of the measured features, so the
engines, the dataset writer and the regression can be checked against known answers in
milliseconds, without MuJoCo. Pass `synthetic_assess` as ``evaluator=`` to `tracktrav.learn.learn`,
`generate` or `SampleTask`.

Test-only: the tests import it as ``_synthetic`` (pytest puts ``tests/`` on the path) and the
benchmarks by putting ``tests/`` on ``sys.path``. Process pools (spawn) copy that path into their
workers, and so does a local Ray instance; a Ray cluster elsewhere needs
``ray.cloudpickle.register_pickle_by_value(_synthetic)`` (see `tests/test_learn_engines.py`).
"""

from __future__ import annotations

import math

import numpy as np

from tracktrav.learn.window import window_features
from tracktrav.result import Assessment


def synthetic_costs(slope, roughness, heading) -> dict[str, np.ndarray]:
    """The closed-form (roll, pitch, G, O, A) of the stand-in, radians and unitless, any shapes."""
    slope, roughness, heading = (np.asarray(v, dtype=float) for v in (slope, roughness, heading))
    t = np.tan(slope)
    pitch = -np.arctan(t * np.cos(heading))
    roll = -np.arctan(t * np.sin(heading))
    return {"roll": roll, "pitch": pitch, "G": 0.2 + 2.0 * roughness,
            "O": (np.abs(roll) + np.abs(pitch)) / math.pi + 0.5 * roughness,
            "A": 1.0 - np.cos(slope) + 0.8 * roughness}


def synthetic_assess(terrain, robot, x, y, yaw, *, method="physics", options=None) -> Assessment:
    """`tracktrav.assess`'s signature and result type, from the closed form `synthetic_costs`."""
    f = window_features(terrain, x, y, yaw, robot.reach)
    c = {k: float(v[0]) for k, v in synthetic_costs(f.slope, f.roughness, f.heading).items()}
    n = robot.n_flippers
    flippers = np.array([0.3 * c["pitch"] * (1 if fl.direction > 0 else -1) + 0.1 * k
                         for k, fl in enumerate(robot.flippers)])
    z = float(terrain.height_at(x, y))
    return Assessment(
        method=method, x=float(x), y=float(y), z=z, roll=c["roll"], pitch=c["pitch"], yaw=float(yaw),
        x_path=float(x), y_path=float(y), yaw_path=float(yaw), dx=0.0, dy=0.0, dyaw=0.0,
        bogie_angles=np.zeros(len(robot.bogie_tracks)), flipper_names=tuple(fl.name for fl in robot.flippers),
        flipper_angles=flippers, flipper_in_contact=np.ones(n, bool), flipper_at_limit=np.zeros(n, bool),
        contacts=np.zeros((0, 3)), support_polygon=np.zeros((0, 3)), tipover_angles=np.zeros(0),
        com=np.array([x, y, z]), G=c["G"], O=c["O"], A=c["A"], converged=True, steps=1, drift_modelled=False,
        timings={"stabilize": 0.0, "articulate": 0.0, "G": 0.0, "O": 0.0, "A": 0.0, "total": 0.0})
