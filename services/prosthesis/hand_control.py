"""The hand's controller: one FingerController per finger, the grasp → per-finger targets."""

from __future__ import annotations

import numpy as np

from services.prosthesis.control import MODES, FingerController, FingerParams
from services.prosthesis.cylinder import CylinderSpec
from services.prosthesis.mechanism import FINGERS, FingerGeometry

GRASP_FINGERS = {"power": ("thumb", "index", "middle", "ring", "little"), "pinch": ("thumb", "index")}


class HandController:
    def __init__(self, mode: str = "mpc", limit_n: float = 10.0, fingers: tuple[FingerGeometry, ...] = FINGERS,
                 params: FingerParams | None = None) -> None:  # fmt: skip
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
        self.names = tuple(g.name for g in fingers)
        self.fingers = [
            FingerController(CylinderSpec(stroke_mm=g.stroke_mm), mode, limit_n, params) for g in fingers
        ]
        self.mode = mode

    def set_mode(self, mode: str) -> None:
        for f in self.fingers:
            f.set_mode(mode)
        self.mode = mode

    def targets_for(self, gesture: str, grasp_force_n: float) -> np.ndarray:
        """Per-finger targets: the grasp force shared by the fingers the grasp uses."""
        active = GRASP_FINGERS.get(gesture, ())
        share = grasp_force_n / len(active) if active else 0.0
        return np.array([share if n in active else 0.0 for n in self.names])

    def step(self, targets_n: np.ndarray, x_mm: np.ndarray, pressures_n: np.ndarray) -> np.ndarray:
        targets, xs = np.asarray(targets_n, dtype=float).tolist(), np.asarray(x_mm, dtype=float).tolist()
        return np.array(
            [f.step(t, x, p) for f, t, x, p in zip(self.fingers, targets, xs, pressures_n, strict=True)]
        )

    @property
    def phases(self) -> list[str]:
        return [f.phase for f in self.fingers]

    def mpc_failures(self) -> int:
        """MPC solves that found no solution, all fingers (each fell back to a safe move)."""
        return sum(f.mpc.failures for f in self.fingers)

    def solve_times_s(self, cpu: bool = False) -> list[float]:
        """Every MPC solve's wall time (or CPU time), all fingers."""
        return [t for f in self.fingers for t in (f.mpc.cpu_times_s if cpu else f.mpc.solve_times_s)]
