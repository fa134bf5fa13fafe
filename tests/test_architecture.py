"""The black-box boundary: the planner, the models and the perception never import the
controller; they see the robot only through the high-level state and the command."""

import ast
import pathlib

import quadstep

PACKAGE = pathlib.Path(quadstep.__file__).parent
WALLED_OFF = ("planning", "motion_models", "perception")


def _imported_modules(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module
            yield from (f"{node.module}.{alias.name}" for alias in node.names)


def test_planning_models_and_perception_never_import_the_controller():
    offenders = []
    for package in WALLED_OFF:
        files = sorted((PACKAGE / package).rglob("*.py"))
        assert files, package
        for path in files:
            for module in _imported_modules(path):
                if module.startswith("quadstep.controller") or module == "quadstep.controller":
                    offenders.append(f"{path.relative_to(PACKAGE)} imports {module}")
    assert offenders == []
