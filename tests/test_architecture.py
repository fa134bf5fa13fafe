"""The black-box boundary: the planner, the models and the perception never import the
robot's side (the controller, the sensing, the station); they see the robot only through
the station's ports, whose types are in the contract module quadstep.interfaces."""

import ast
import pathlib

import quadstep

PACKAGE = pathlib.Path(quadstep.__file__).parent
WALLED_OFF = ("planning", "motion_models", "perception")
# The robot's side of the station's ports.
ROBOT_SIDE = ("quadstep.controller", "quadstep.sensing", "quadstep.station")


def _imported_modules(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def _offenders(forbidden):
    offenders = []
    for package in WALLED_OFF:
        files = sorted((PACKAGE / package).rglob("*.py"))
        assert files, package
        for path in files:
            for module in _imported_modules(path):
                if any(module == name or module.startswith(name + ".") for name in forbidden):
                    offenders.append(f"{path.relative_to(PACKAGE)} imports {module}")
    return offenders


def test_planning_models_and_perception_never_import_the_controller():
    assert _offenders(("quadstep.controller",)) == []


def test_planning_models_and_perception_import_only_the_contract_of_the_robot_side():
    assert _offenders(ROBOT_SIDE) == []
    # The contract itself is what they import (the check sees it).
    assert _offenders(("quadstep.interfaces",))
