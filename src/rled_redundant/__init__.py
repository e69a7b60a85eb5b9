"""rled_redundant: rigid-link electrically driven redundant arms on Pinocchio.

The public API in one place; each name lives in the module of its concept. Importing the
package starts nothing (no compiler, no background process) and loads the robot model's
modules only when one of their names is first used.
"""

from .exceptions import (
    CompileError, FrameNotFoundError, MalformedUrdfError, ParameterError, ResultsError, RledError, RobotModelError,
    ScenarioError, SimulationDiverged, SingularConfigurationError, SingularMassMatrixError, StateSizeError,
    UnsupportedRobotError, UrdfNotFoundError,
)

__version__ = "0.2.0"

#: Names imported on first use (PEP 562): importing the package, as the command does before
#: anything else, loads no NumPy and no Pinocchio, so a Ctrl-C is the command's from the start.
_LAZY = {
    "model": ("GRAVITY_ALONG_AXES", "GRAVITY_IN_PLANE", "InertialPerturbation", "KnownTerms", "RobotModel", "TaskKind"),
    "urdf": ("PAPER_3R", "PLANAR_4R", "PlanarArmSpec", "planar_arm_urdf"),
}


def __getattr__(name: str):
    for module, names in _LAZY.items():
        if name in names:
            import importlib

            value = getattr(importlib.import_module(f".{module}", __name__), name)
            globals()[name] = value
            return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "CompileError", "FrameNotFoundError", "MalformedUrdfError", "ParameterError", "ResultsError", "RledError",
    "RobotModelError", "ScenarioError", "SimulationDiverged", "SingularConfigurationError", "SingularMassMatrixError",
    "StateSizeError",
    "UnsupportedRobotError", "UrdfNotFoundError", "GRAVITY_ALONG_AXES", "GRAVITY_IN_PLANE", "InertialPerturbation",
    "KnownTerms", "RobotModel", "TaskKind", "PAPER_3R", "PLANAR_4R", "PlanarArmSpec", "planar_arm_urdf",
]
