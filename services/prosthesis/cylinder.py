"""Micro electric cylinder: first-order position servo with stroke, speed and deadband limits.

The controllers' model is the paper's x(k+1) = a·x(k) + (1 − a)·u(k) at the control rate; the
plant integrates the same first-order law at 1 kHz and adds what the real unit does besides:
it cannot move faster than its rated speed, and its servo stops within ±0.03 mm of the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CONTROL_DT_S = 0.01  # the prosthesis controller runs at 100 Hz


@dataclass(frozen=True)
class CylinderSpec:
    stroke_mm: float = 16.0
    tau_s: float = 0.03  # first-order time constant of the position servo
    speed_mm_s: float = 25.0
    deadband_mm: float = 0.03  # the servo settles anywhere within this of its command
    encoder_mm: float = 0.01  # resolution of the position reading

    def a(self, dt_s: float = CONTROL_DT_S) -> float:
        """The pole of the discrete model at step dt_s."""
        return math.exp(-dt_s / self.tau_s)


class Cylinders:
    """All of a hand's cylinders, stepped together (vectorised over fingers)."""

    def __init__(self, specs: list[CylinderSpec]) -> None:
        self.specs = specs
        self.stroke = np.array([s.stroke_mm for s in specs])
        self.speed = np.array([s.speed_mm_s for s in specs])
        self.deadband = np.array([s.deadband_mm for s in specs])
        self.encoder = np.array([s.encoder_mm for s in specs])
        self.tau = np.array([s.tau_s for s in specs])
        self.x = np.zeros(len(specs))
        self.v = np.zeros(len(specs))
        self._per_dt: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def step(self, u: np.ndarray, dt_s: float) -> np.ndarray:
        gain, max_move = self._per_dt.get(dt_s) or self._constants(dt_s)
        u = np.minimum(np.maximum(u, 0.0), self.stroke)
        error = u - self.x
        move = np.minimum(np.maximum(error * gain, -max_move), max_move)
        move = np.where(np.abs(error) < self.deadband, 0.0, move)
        self.x = np.minimum(np.maximum(self.x + move, 0.0), self.stroke)
        self.v = move / dt_s
        return self.x

    def _constants(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The step's gain and speed limit for a time step, computed once (the plant steps at 1 kHz)."""
        c = self._per_dt[dt_s] = (1.0 - np.exp(-dt_s / self.tau), self.speed * dt_s)
        return c

    def reading(self) -> np.ndarray:
        """What the position sensor reports: the encoder's resolution."""
        return np.round(self.x / self.encoder) * self.encoder
