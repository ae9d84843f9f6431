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
    """All of a hand's cylinders. The state is per finger in plain floats: the plant steps them
    ten times per control period and numpy's per-call cost on five values was most of that
    (`step_all` is that inner step on lists; `step` the same with arrays)."""

    def __init__(self, specs: list[CylinderSpec], drive: CylinderDriveConfig | None = None) -> None:
        self.specs = specs
        self.drive = drive or CylinderDriveConfig(stiction_mm=0.0, stiction_mm_per_n=0.0, backlash_mm=0.0)
        d = self.drive
        self._sticks = d.stiction_mm > 0 or d.stiction_mm_per_n > 0
        self._stroke = [s.stroke_mm for s in specs]
        self._deadband = [s.deadband_mm for s in specs]
        self.encoder = np.array([s.encoder_mm for s in specs])
        n = len(specs)
        self._x = [0.0] * n
        self._v = [0.0] * n
        self._finger = [0.0] * n  # the linkage's position after the play
        self._moving = [False] * n
        self._per_dt: dict[float, tuple[list[float], list[float]]] = {}

    @property
    def x(self) -> np.ndarray:
        """The rods' positions (mm)."""
        return np.array(self._x)

    @property
    def v(self) -> np.ndarray:
        return np.array(self._v)

    @property
    def finger_mm(self) -> np.ndarray:
        """The finger linkages' positions after the play (mm)."""
        return np.array(self._finger)

    def step(self, u: np.ndarray, dt_s: float, load_n: np.ndarray | None = None) -> np.ndarray:
        """Move the rods towards the commands for dt_s; returns the rod positions (mm)."""
        loads = [None] * len(self.specs) if load_n is None else np.asarray(load_n, dtype=float).tolist()
        self.step_all(np.asarray(u, dtype=float).tolist(), dt_s, loads)
        return self.x

    def step_all(self, u: list[float], dt_s: float, loads: list[float | None]) -> list[float]:
        """Every rod towards its command for dt_s, each under its finger's load (None: unloaded);
        returns the finger linkages' positions (mm). One call per 1 ms step: the plant's inner loop."""
        gains, max_moves = self._per_dt.get(dt_s) or self._constants(dt_s)
        xs, vs, fingers, movings = self._x, self._v, self._finger, self._moving
        sticks, d, backlash = self._sticks, self.drive, self.drive.backlash_mm
        out = []
        for i, ui in enumerate(u):
            stroke = self._stroke[i]
            ui = stroke if ui > stroke else (ui if ui > 0.0 else 0.0)
            x = xs[i]
            error = ui - x
            max_move = max_moves[i]
            move = error * gains[i]
            move = max_move if move > max_move else (-max_move if move < -max_move else move)
            load = loads[i]
            if sticks:  # max(a, b) as `b if b > a else a`: the same value, without the call
                breakaway = d.stiction_mm + d.stiction_mm_per_n * (
                    0.0 if load is None else (0.0 if load < 0.0 else load)
                )
                moving = abs(error) >= self._deadband[i] if movings[i] else abs(error) > breakaway
                movings[i] = moving
                if not moving:
                    move = 0.0
            elif abs(error) < self._deadband[i]:
                move = 0.0
            x += move
            x = xs[i] = stroke if x > stroke else (x if x > 0.0 else 0.0)
            vs[i] = move / dt_s
            if backlash <= 0:
                finger = x
            elif load is not None and load > 0:  # loaded: on the rod's flank
                finger = x - backlash
                finger = 0.0 if finger < 0.0 else finger
            else:  # the play operator (sensors.play) on one value
                centre, half = x - 0.5 * backlash, 0.5 * backlash
                low, high = centre - half, centre + half
                finger = fingers[i]
                finger = low if low > finger else finger
                finger = high if high < finger else finger  # min(a, b) is `b if b < a else a`
                finger = 0.0 if finger < 0.0 else finger
            fingers[i] = finger
            out.append(finger)
        return out

    def _constants(self, dt_s: float) -> tuple[list[float], list[float]]:
        """The step's gain and speed limit for a time step, computed once (the plant steps at 1 kHz)."""
        gains = (1.0 - np.exp(-dt_s / np.array([s.tau_s for s in self.specs]))).tolist()
        c = self._per_dt[dt_s] = (gains, [s.speed_mm_s * dt_s for s in self.specs])
        return c

    def reading(self) -> np.ndarray:
        """What the position sensor reports: the encoder's resolution."""
        return np.round(self.x / self.encoder) * self.encoder
