"""tracktrav: stable state and traversability costs of articulated tracked robots on 3D terrain.

The top-level API::

    terrain = tracktrav.Terrain.load("dem.npz")
    robot = tracktrav.RobotModel.load("talos")
    a = tracktrav.assess(terrain, robot, x, y, yaw)          # one state -> Assessment
    b = tracktrav.assess_many(terrain, robot, states)         # (N, 3) -> BatchAssessment
    s = tracktrav.stable_states(terrain, robot, states)       # (N, 3) -> StableStates (no costs)
    p = tracktrav.plan(terrain, robot, (x, y, yaw), (gx, gy))  # start, goal -> Path

The names are imported on first use (PEP 562), so that ``import tracktrav`` and the command
line's ``--help`` do not load numba, SciPy or MuJoCo.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from .errors import InputError, MissingExtraError, PhysicsError, TracktravError

__version__ = "0.1.0"

#: public name -> the module that defines it (imported when the name is first used)
_LAZY = {
    "AssessOptions": ".options",
    "assess": ".pipeline",
    "assess_many": ".pipeline",
    "stable_states": ".pipeline",
    "Path": ".plan",
    "PlanWeights": ".plan",
    "Assessment": ".result",
    "BatchAssessment": ".result",
    "StableStates": ".result",
    "Status": ".status",
    "RobotModel": ".robot",
    "Terrain": ".terrain",
}

__all__ = ["Terrain", "RobotModel", "AssessOptions", "Assessment", "BatchAssessment", "StableStates", "Status", "assess",
           "assess_many", "stable_states", "plan", "Path", "PlanWeights", "TracktravError", "InputError", "PhysicsError",
           "MissingExtraError"]

if TYPE_CHECKING:  # what the names are, for type checkers and IDEs
    from . import plan  # callable: tracktrav.plan(terrain, robot, start, goal) -> Path
    from .options import AssessOptions
    from .pipeline import assess, assess_many, stable_states
    from .plan import Path, PlanWeights
    from .result import Assessment, BatchAssessment, StableStates
    from .status import Status
    from .robot import RobotModel
    from .terrain import Terrain


def __getattr__(name: str):
    if name == "plan":  # the package itself is callable (`tracktrav.plan(...)`)
        return importlib.import_module(".plan", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    try:  # a subpackage, as after the eager imports this package once made (`tracktrav.terrain.generators`)
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__all__})
