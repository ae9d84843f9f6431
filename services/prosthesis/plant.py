"""The simulated prosthetic hand grasping one soft object: cylinders → joints → contacts → sensors.

Geometry depends only on each cylinder's displacement, so every phalanx's penetration into the
object is tabulated once over the stroke (0.01 mm steps) and the 1 kHz physics is a few
vectorised look-ups. Each finger meets its own patch of the object's surface (the object is held
still by the palm). Every contact has the finger's flexible pad in series with the object, and the
distal one the passive DIP spring as well, which lets the distal phalanx yield and wrap the object.

What a controller may see is `Readings` (cylinder positions and pressure readings); the true
forces are in `truth_force_n`, for scoring only.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from services.prosthesis.cylinder import CONTROL_DT_S, Cylinders, CylinderSpec
from services.prosthesis.mechanism import FINGERS, FingerGeometry, joint_angles, phalanx_segments
from services.prosthesis.objects import _GRID, SoftObject
from services.prosthesis.sensors import SensorSpec, read_pressures

X_STEP_MM = 0.01
PHYSICS_DT_S = 0.001
MAX_PHALANGES = 3
PAD_N_MM = 2.0  # the flexible finger pad over every phalanx ("rigid–flexible" fingers)
DIP_SPRING_N_MM = 0.8  # stiffness of the passive DIP as felt at the distal contact


@dataclass
class Readings:
    x_mm: np.ndarray  # (fingers,) cylinder position sensor
    pressure_n: np.ndarray  # (fingers, 3) one sensor per phalanx; the thumb's third is always 0


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


@lru_cache(maxsize=64)
def depth_table(finger: FingerGeometry, obj: SoftObject) -> np.ndarray:
    """(3, n) penetration (mm, ≥ 0) of each phalanx's palmar surface for x = 0, 0.01, … stroke."""
    xs = np.arange(0.0, finger.stroke_mm + X_STEP_MM / 2, X_STEP_MM)
    centre = np.array(obj.centre_mm)
    out = np.zeros((MAX_PHALANGES, len(xs)))
    for i, x in enumerate(xs):
        for j, (a, b) in enumerate(phalanx_segments(finger, joint_angles(finger, float(x)))):
            out[j, i] = obj.radius_mm + finger.thickness_mm / 2 - _segment_distance(centre, a, b)
    return np.maximum.accumulate(np.maximum(out, 0.0), axis=1)  # the object stops the finger: no exit


@lru_cache(maxsize=16)
def series_table(obj: SoftObject, spring_n_mm: float) -> np.ndarray:
    """Contact force over the penetration grid with a linear spring in series with the object:
    F = F_el(δo) = k(δ − δo), solved for δo by bisection on the whole grid at once."""
    lo, hi = np.zeros_like(_GRID), _GRID.copy()
    for _ in range(40):
        mid = (lo + hi) / 2
        too_deep = obj.elastic_force(mid) > spring_n_mm * (_GRID - mid)
        hi = np.where(too_deep, mid, hi)
        lo = np.where(too_deep, lo, mid)
    return obj.elastic_force(lo)


class ProstheticHand:
    def __init__(self, obj: SoftObject, fingers: tuple[FingerGeometry, ...] = FINGERS, seed: int = 0,
                 sensor: SensorSpec | None = None) -> None:  # fmt: skip
        self.obj = obj
        self.fingers = fingers
        self.cylinders = Cylinders([CylinderSpec(stroke_mm=g.stroke_mm) for g in fingers])
        n = len(fingers)
        width = max(len(depth_table(g, obj)[0]) for g in fingers)
        self._depth = np.zeros((n, MAX_PHALANGES, width + 1))
        for f, g in enumerate(fingers):
            t = depth_table(g, obj)
            self._depth[f, :, : t.shape[1]] = t
            self._depth[f, :, t.shape[1] :] = t[:, -1:]
        # each stroke step's depths and the slope to the next: one look-up interpolates them
        self._depth_and_slope = np.stack([self._depth[:, :, :-1], np.diff(self._depth, axis=2)], axis=1)
        self._depth_and_slope = np.ascontiguousarray(
            self._depth_and_slope.transpose(0, 3, 1, 2)
        )  # (n, x, 2, 3)
        self._rows = np.arange(n)
        self._dip = np.array([g.has_dip for g in fingers])
        self._dip_rows = np.flatnonzero(self._dip)
        self._pad = series_table(obj, PAD_N_MM)
        self._distal = series_table(obj, 1.0 / (1.0 / PAD_N_MM + 1.0 / DIP_SPRING_N_MM))
        self._rng = np.random.default_rng(seed)
        self._sensor = sensor or SensorSpec()
        self._prev_depth = np.zeros((n, MAX_PHALANGES))
        self._relax_state = np.zeros((n, MAX_PHALANGES))
        self.contact_n = np.zeros((n, MAX_PHALANGES))
        self.faults = np.full((n, MAX_PHALANGES), "ok", dtype=object)
        self.time_s = 0.0

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    def depth(self, x_mm: np.ndarray) -> np.ndarray:
        pos = np.maximum(x_mm, 0.0) / X_STEP_MM
        i0 = np.minimum(pos.astype(int), self._depth.shape[2] - 2)
        table = self._depth_and_slope[self._rows, i0]  # (n, 2, 3): depth at i0, slope to i0 + 1
        return table[:, 0] + table[:, 1] * (pos - i0)[:, None]

    def _physics(self, u: np.ndarray) -> None:
        x = self.cylinders.step(u, PHYSICS_DT_S)
        d = self.depth(x)
        elastic = np.interp(d, _GRID, self._pad, left=0.0)
        dip = self._dip_rows
        elastic[dip, 2] = np.interp(d[dip, 2], _GRID, self._distal, left=0.0)
        rate = (d - self._prev_depth) * (1.0 / PHYSICS_DT_S)
        self._prev_depth = d
        o = self.obj
        self._relax_state += (PHYSICS_DT_S / o.relax_s) * (elastic - self._relax_state)
        f = elastic * (1.0 + o.impact_s_per_mm * rate) - o.relax * self._relax_state
        self.contact_n = np.where(d > 0, np.maximum(f, 0.0), 0.0)
        self.time_s += PHYSICS_DT_S

    def step(self, u_mm: np.ndarray, dt_s: float = CONTROL_DT_S) -> Readings:
        """Hold the commands for one control period, integrate at 1 kHz, return what sensors read."""
        u = np.asarray(u_mm, dtype=float)
        steps = max(1, round(dt_s / PHYSICS_DT_S))
        if self._at_rest(u):  # an open hand commanded open: every step would leave it as it is
            self.time_s += steps * PHYSICS_DT_S
        else:
            for _ in range(steps):
                self._physics(u)
        return self.read()

    def _at_rest(self, u: np.ndarray) -> bool:
        return not (u.any() or self.cylinders.x.any() or self.contact_n.any() or self._relax_state.any()
                    or self._prev_depth.any())  # fmt: skip

    def read(self) -> Readings:
        pressures = read_pressures(self.contact_n, self._rng, self._sensor, self.faults)
        pressures[~self._dip, 2] = 0.0
        return Readings(self.cylinders.reading(), pressures)

    def truth_force_n(self) -> np.ndarray:
        """Per finger, the force the object really feels (proximal + middle + distal)."""
        return self.contact_n.sum(axis=1)
