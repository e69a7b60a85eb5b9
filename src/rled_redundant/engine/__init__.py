"""The engine: one generic loop for every closed loop (:mod:`.loop`), the composition of a
system's components by their schemas (:mod:`.compose`), and running it (:mod:`.simulate`)."""

from .compose import Component, Composition, System, compose
from .simulate import ENGINES, SimulationOptions, simulate

__all__ = ["Component", "Composition", "System", "compose", "SimulationOptions", "simulate", "ENGINES"]
