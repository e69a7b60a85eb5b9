"""The results of one run: time-major arrays, the configuration that produced them and
how the run ended. Saved and loaded without loss (``.npz`` with the configuration as JSON)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exceptions import ResultsNotFoundError

__all__ = ["Results", "COMPLETED"]

COMPLETED = "completed"


@dataclass
class Results:
    """A run.

    Attributes:
        t: sample times, shape (K,) [s].
        signals: name → array of shape (K, …): q [rad], v [rad/s], I [A], U [V] (commanded),
            U_applied [V], tau [N·m], z, z_d, e [m], e_N [rad/s], r [rad/s], I_d [A],
            lyapunov, adaptive-parameter norms, limit hits, …
        config: everything that produced the run (JSON-serialisable).
        status: ``"completed"`` or why the run stopped.
        wall_time: seconds the run took.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    config: dict = field(default_factory=dict)
    status: str = COMPLETED
    wall_time: float = 0.0

    @property
    def completed(self) -> bool:
        return self.status == COMPLETED

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"No signal '{name}' in these results; they have: {', '.join(sorted(self.signals))}.") from None

    def __contains__(self, name: str) -> bool:
        return name == "t" or name in self.signals

    @property
    def final_time(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {"config": self.config, "status": self.status, "wall_time": self.wall_time}
        arrays = {f"signal__{k}": v for k, v in self.signals.items()}
        # not compressed: logged trajectories are noise to zlib (5 % smaller, 0.6 s for a 20 s run)
        np.savez(path, t=self.t, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Results":
        path = Path(path)
        if not path.is_file():
            raise ResultsNotFoundError(f"Results file not found: '{path}'. Give the .npz written by `rled-redundant run`.")
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            signals = {k[len("signal__"):]: data[k] for k in data.files if k.startswith("signal__")}
            t = data["t"]
        return cls(t=t, signals=signals, config=meta["config"], status=meta["status"], wall_time=meta["wall_time"])
