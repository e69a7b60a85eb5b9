"""rled_redundant: rigid-link electrically driven redundant arms on Pinocchio.

The public API in one place; each name lives in the module of its concept. Importing the
package starts nothing (no compiler, no background process).
"""

from .exceptions import (
    CompileError, FrameNotFoundError, MalformedUrdfError, ParameterError, ResultsError, RledError, RobotModelError,
    ScenarioError, SimulationDiverged, SingularConfigurationError, SingularMassMatrixError, StateSizeError,
    UnsupportedRobotError, UrdfNotFoundError,
)
from .model import GRAVITY_ALONG_AXES, GRAVITY_IN_PLANE, InertialPerturbation, KnownTerms, RobotModel, TaskKind
from .urdf import PAPER_3R, PLANAR_4R, PlanarArmSpec, planar_arm_urdf

__version__ = "0.2.0"

__all__ = [
    "CompileError", "FrameNotFoundError", "MalformedUrdfError", "ParameterError", "ResultsError", "RledError",
    "RobotModelError", "ScenarioError", "SimulationDiverged", "SingularConfigurationError", "SingularMassMatrixError",
    "StateSizeError",
    "UnsupportedRobotError", "UrdfNotFoundError", "GRAVITY_ALONG_AXES", "GRAVITY_IN_PLANE", "InertialPerturbation",
    "KnownTerms", "RobotModel", "TaskKind", "PAPER_3R", "PLANAR_4R", "PlanarArmSpec", "planar_arm_urdf",
]
