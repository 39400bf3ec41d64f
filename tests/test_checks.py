"""The boundary checks of `tracktrav._checks`: one message per concept, wherever it is checked."""

import numpy as np
import pytest

from tracktrav import AssessOptions, InputError, RobotModel
from tracktrav._checks import check_method
from tracktrav.options import check_options, weights_for
from tracktrav.robot.model import check_robot
from tracktrav.terrain.dem import check_terrain
from tracktrav.robot import CostWeights
from tracktrav.terrain import generators


@pytest.fixture(scope="module")
def talos():
    return RobotModel.load("talos")


def test_objects_of_the_right_type_pass_through(talos):
    terrain = generators.plane(1.0, 0.1)
    assert check_terrain(terrain) is terrain
    assert check_robot(talos) is talos
    assert check_method("quasistatic") == "quasistatic"
    options = AssessOptions(friction=2.0)
    assert check_options(options) is options


def test_options_from_none_and_from_a_dict():
    assert check_options(None) == AssessOptions()
    assert check_options({"friction": 2.0, "max_steps": 7}) == AssessOptions(friction=2.0, max_steps=7)


@pytest.mark.parametrize("call, message", [
    (lambda: check_terrain(np.zeros((3, 3))), r"^terrain must be a tracktrav Terrain, got ndarray$"),
    (lambda: check_terrain("dem.npz", "base"), r"^base must be a tracktrav Terrain, got str$"),
    (lambda: check_robot("talos"), r"^robot must be a tracktrav RobotModel, got str$"),
    (lambda: check_options((1, 2)), r"^options must be an AssessOptions or a dict of its fields, got tuple$"),
    (lambda: check_options({"fricton": 1}), r"^unknown option\(s\) fricton; known: "),
    (lambda: check_method("ode"), r"^method must be one of physics, quasistatic, got 'ode'$"),
])
def test_wrong_objects_are_named(call, message):
    with pytest.raises(InputError, match=message):
        call()


def test_weights_of_O_the_calls_else_the_robots(talos):
    robot = RobotModel(**{**talos.__dict__, "cost_weights": CostWeights(roll=1.0, pitch=2.0, yaw=0.5)})
    assert weights_for(robot, AssessOptions()) == (1.0, 2.0, 0.5)
    assert weights_for(robot, AssessOptions(weights=[3, 0, 1])) == (3.0, 0.0, 1.0)


@pytest.mark.parametrize("weights, message", [
    ((1.0, float("nan"), 1.0), r"^option weights must be finite"),
    ((1.0, -1.0, 1.0), r"^option weights must be >= 0"),
    ((0, 0, 0), r"^option weights must have a positive sum"),
    ((1.0, 1.0), r"^option weights must be three numbers"),
])
def test_option_weights_are_checked_as_the_cost_checks_them(weights, message):
    with pytest.raises(InputError, match=message):
        AssessOptions(weights=weights)


def test_option_weights_are_kept_as_floats():
    options = AssessOptions(weights=[1, 2, 3])
    assert options.weights == (1.0, 2.0, 3.0) and hash(options)  # a tuple: the frozen options stay hashable


def test_checks_imports_no_tracktrav_module_above_it():
    """`_checks.py` sits at the bottom: the type checks live beside their types, so it imports none of them."""
    import ast
    from pathlib import Path

    import tracktrav._checks as checks

    tree = ast.parse(Path(checks.__file__).read_text(encoding="utf-8"))
    internal = set()
    for node in ast.walk(tree):  # lazy imports inside functions included
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("tracktrav")):
            internal.add((node.module or "").removeprefix("tracktrav.") or ",".join(a.name for a in node.names))
        elif isinstance(node, ast.Import):
            internal.update(a.name.removeprefix("tracktrav.") for a in node.names if a.name.startswith("tracktrav"))
    assert internal <= {"errors"}, f"_checks.py imports {sorted(internal - {'errors'})} from tracktrav"
