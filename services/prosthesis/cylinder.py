"""Micro electric cylinder: first-order position servo with stroke, speed and deadband limits.

The controllers' model is the paper's x(k+1) = a·x(k) + (1 − a)·u(k) at the control rate; the
plant integrates the same first-order law at 1 kHz and adds what the real unit does besides:
it cannot move faster than its rated speed, and its servo stops within ±0.03 mm of the command.
On the bench plant (`CylinderDriveConfig`) the lead screw also sticks: from rest the servo breaks
away only once its error passes `stiction_mm + stiction_mm_per_n·load` (then it runs on until
inside the deadband: stick–slip), and the rod drives the finger linkage through a play of
`backlash_mm`: a finger the object pushes on sits on the rod's flank, an unloaded one stays where
the rod left it until the rod takes up the play. The encoder reads the rod, not the finger.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from services.prosthesis.config import CylinderDriveConfig
from services.prosthesis.sensors import play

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

    def __init__(self, specs: list[CylinderSpec], drive: CylinderDriveConfig | None = None) -> None:
        self.specs = specs
        self.drive = drive or CylinderDriveConfig(stiction_mm=0.0, stiction_mm_per_n=0.0, backlash_mm=0.0)
        self.stroke = np.array([s.stroke_mm for s in specs])
        self.speed = np.array([s.speed_mm_s for s in specs])
        self.deadband = np.array([s.deadband_mm for s in specs])
        self.encoder = np.array([s.encoder_mm for s in specs])
        self.tau = np.array([s.tau_s for s in specs])
        self.x = np.zeros(len(specs))
        self.v = np.zeros(len(specs))
        self.finger_mm = np.zeros(len(specs))  # the linkage's position after the play
        self._moving = np.zeros(len(specs), dtype=bool)
        self._per_dt: dict[float, tuple[np.ndarray, np.ndarray]] = {}

    def step(self, u: np.ndarray, dt_s: float, load_n: np.ndarray | None = None) -> np.ndarray:
        """Move the rods towards the commands for dt_s; returns the rod positions (mm)."""
        gain, max_move = self._per_dt.get(dt_s) or self._constants(dt_s)
        u = np.minimum(np.maximum(u, 0.0), self.stroke)
        error = u - self.x
        move = np.minimum(np.maximum(error * gain, -max_move), max_move)
        d = self.drive
        if d.stiction_mm > 0 or d.stiction_mm_per_n > 0:
            load = 0.0 if load_n is None else np.maximum(load_n, 0.0)
            breakaway = d.stiction_mm + d.stiction_mm_per_n * load
            self._moving = np.where(self._moving, np.abs(error) >= self.deadband, np.abs(error) > breakaway)
            move = np.where(self._moving, move, 0.0)
        else:
            move = np.where(np.abs(error) < self.deadband, 0.0, move)
        self.x = np.minimum(np.maximum(self.x + move, 0.0), self.stroke)
        self.v = move / dt_s
        self.finger_mm = self._linkage(load_n)
        return self.x

    def _linkage(self, load_n: np.ndarray | None) -> np.ndarray:
        b = self.drive.backlash_mm
        if b <= 0:
            return self.x
        free = play(self.finger_mm, self.x - 0.5 * b, np.full_like(self.x, b))
        if load_n is None:
            return np.maximum(free, 0.0)
        return np.maximum(np.where(load_n > 0, self.x - b, free), 0.0)  # loaded: on the rod's flank

    def _constants(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The step's gain and speed limit for a time step, computed once (the plant steps at 1 kHz)."""
        c = self._per_dt[dt_s] = (1.0 - np.exp(-dt_s / self.tau), self.speed * dt_s)
        return c

    def reading(self) -> np.ndarray:
        """What the position sensor reports: the encoder's resolution."""
        return np.round(self.x / self.encoder) * self.encoder
