"""Controllers: the proposed RLED backstepping controller and the torque-level baseline."""

from .base import ControlOutput, Controller, StateLayout, TaskSpaceGains, TaskSpaceStage
from .baseline import TorqueLevelController
from .open_loop import ConstantInput
from .proposed import CurrentLoopGains, ProposedController
from .task_space import TaskTerms, network_input, task_space_terms

__all__ = [
    "ControlOutput", "Controller", "StateLayout", "TaskSpaceGains", "TaskSpaceStage",
    "TorqueLevelController", "ConstantInput", "CurrentLoopGains", "ProposedController", "TaskTerms",
    "network_input", "task_space_terms",
]
