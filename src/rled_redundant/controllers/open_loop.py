"""A constant command: open-loop runs through the same simulator as the controllers."""

from __future__ import annotations

import numpy as np

from .base import ControlOutput, StateLayout

__all__ = ["ConstantInput"]


class ConstantInput:
    """Applies ``command`` (voltages, or torques with ``output_kind="torque"``) at all times."""

    def __init__(self, command, output_kind: str = "voltage"):
        self.command = np.asarray(command, dtype=float)
        if output_kind not in ("voltage", "torque"):
            raise ValueError(f"output_kind must be 'voltage' or 'torque', got {output_kind!r}.")
        self.output_kind = output_kind
        self.layout = StateLayout()
        self._rate = np.zeros(0)

    def initial_state(self, t: float = 0.0, q=None, v=None, current=None) -> np.ndarray:
        return np.zeros(0)

    def evaluate(self, t, q, v, current, zc, want_signals=False) -> ControlOutput:
        return ControlOutput(self.command, self._rate, {} if want_signals else None)

    def lyapunov(self, signals, M, inductance, zc) -> float:
        return float("nan")  # no closed loop, no Lyapunov function

    def to_dict(self) -> dict:
        return {"kind": "constant", "command": self.command.tolist(), "output_kind": self.output_kind}
