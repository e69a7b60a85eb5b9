"""rled_redundant: rigid-link electrically driven redundant arms on Pinocchio.

The public API in one place; each name lives in the module of its concept.
"""

from .exceptions import (
    FrameNotFoundError, MalformedUrdfError, ParameterError, RledError, RobotModelError,
    ScenarioError, SimulationDiverged, SingularConfigurationError, StateSizeError,
    UnsupportedRobotError, UrdfNotFoundError,
)
from .model import GRAVITY_ALONG_AXES, GRAVITY_IN_PLANE, InertialPerturbation, RobotModel, TaskKind
from .motors import MotorParameters
from .plant import PAPER_TORQUE_DISTURBANCE, Disturbance, Friction, FrictionKind, RLEDPlant
from .urdf import PAPER_3R, PLANAR_4R, PlanarArmSpec, planar_arm_urdf

__version__ = "0.1.0"

from . import ahead as _ahead

_ahead.activate()  # the laws `rled-redundant compile` compiled ahead of time, if any (rled_redundant.ahead)
