"""quadstep: perceptive footstep planning for a blind, velocity-commanded quadruped controller."""

import os as _os

__version__ = "0.1.0"


def project_root() -> str:
    """The repository root: where models/, scenarios/ and diagrams/ live.

    quadstep is installed in editable mode from its checkout, so the data folders
    sit two levels above this package. QUADSTEP_ROOT overrides it.
    """
    return _os.environ.get(
        "QUADSTEP_ROOT",
        _os.path.abspath(_os.path.join(_os.path.dirname(__file__), "..", "..")))


def resource_path(*parts: str) -> str:
    """A path below the project root, e.g. resource_path("scenarios", "paper.yaml")."""
    return _os.path.join(project_root(), *parts)
