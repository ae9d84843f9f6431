"""The simulated prosthetic hand grasping one soft object: cylinders → joints → contacts → sensors.

Geometry depends only on each finger linkage's displacement, so every phalanx's signed
penetration into the object is tabulated once over the stroke (0.01 mm steps) and the 1 kHz
physics is a few vectorised look-ups. Every contact has the finger's flexible pad in series with
the object, and the distal one the passive DIP spring as well, which lets the distal phalanx
yield and wrap the object.

The bench's difficulties (Wu & Wu 2025 name them as the sources of their errors), each a seeded
model with its parameters in `PlantConfig` (docs/algorithms.md, "The bench plant"):
- film sensors (`sensors.FilmSensors`): threshold, low sensitivity, quantisation, noise,
  hysteresis, their own sample rate and delay;
- the object's unknown stiffness: scaled per trial by U(1 ± `stiffness_spread`), with a
  Hunt–Crossley viscoelastic contact and stress relaxation (`objects`);
- the object moves in the hand: each finger's surface patch is offset (so fingers touch at
  different times), the object is pushed away from a finger pressing harder than the grasp's
  mean against the grip's compliance and its own inertia, and it drifts (seeded, slow);
- bounce: the finger's structure flexes with its own inertia, so a stiff object throws it back;
- the cylinders' stick–slip friction and backlash (`cylinder.Cylinders`).

What a controller may see is `Readings` (cylinder positions and pressure readings); the true
forces are in `truth_force_n`, for scoring only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from services.prosthesis.config import PlantConfig
from services.prosthesis.cylinder import CONTROL_DT_S, Cylinders, CylinderSpec
from services.prosthesis.mechanism import FINGERS, FingerGeometry, joint_angles, phalanx_segments
from services.prosthesis.objects import _GRID, SoftObject, hunt_crossley
from services.prosthesis.sensors import FilmSensors

X_STEP_MM = 0.01
PHYSICS_DT_S = 0.001
MAX_PHALANGES = 3
PAD_N_MM = 2.0  # the flexible finger pad over every phalanx ("rigid–flexible" fingers)
DIP_SPRING_N_MM = 0.8  # stiffness of the passive DIP as felt at the distal contact
KG_TO_N_S2_PER_MM = 1e-3  # F = m·a with a in mm/s²
DEEP_GAP_MM = 20.0  # gaps are stored down to this (no phalanx shifts further)


@dataclass
class Readings:
    x_mm: np.ndarray  # (fingers,) cylinder position sensor
    pressure_n: np.ndarray  # (fingers, 3) one sensor per phalanx; the thumb's third is always 0


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * ab)))


@lru_cache(maxsize=64)
def depth_table(finger: FingerGeometry, radius_mm: float, centre_mm: tuple[float, float]) -> np.ndarray:
    """(3, n) signed penetration (mm, < 0: a gap) of each phalanx's palmar surface into a circular
    section, for x = 0, 0.01, … stroke."""
    xs = np.arange(0.0, finger.stroke_mm + X_STEP_MM / 2, X_STEP_MM)
    centre = np.array(centre_mm)
    out = np.full((MAX_PHALANGES, len(xs)), -DEEP_GAP_MM)
    for i, x in enumerate(xs):
        for j, (a, b) in enumerate(phalanx_segments(finger, joint_angles(finger, float(x)))):
            out[j, i] = radius_mm + finger.thickness_mm / 2 - _segment_distance(centre, a, b)
    out = np.maximum(out, -DEEP_GAP_MM)
    return np.maximum.accumulate(out, axis=1)  # the object stops the finger: no exit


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


def _oscillator(stiffness: float, mass_kg: float, ratio: float) -> tuple[float, float]:
    """(k, c) in N/mm and N·s/mm of a mass–spring–damper with this damping ratio."""
    m = mass_kg * KG_TO_N_S2_PER_MM
    return stiffness, 2.0 * ratio * math.sqrt(stiffness * m)


class ProstheticHand:
    def __init__(self, obj: SoftObject, fingers: tuple[FingerGeometry, ...] = FINGERS, seed: int = 0,
                 plant: PlantConfig | None = None) -> None:  # fmt: skip
        self.plant = p = plant or PlantConfig()
        rng = np.random.default_rng(seed)
        n = len(fingers)
        # the trial's draws, in a fixed order so that a seed always gives the same bench
        self.stiffness_scale = 1.0 + rng.uniform(-1.0, 1.0) * p.contact.stiffness_spread
        self.contact_offset_mm = rng.normal(0.0, 1.0, n) * p.motion.contact_offset_mm
        self._rng = rng
        self.obj = obj.scaled(self.stiffness_scale)
        self.fingers = fingers
        self.cylinders = Cylinders([CylinderSpec(stroke_mm=g.stroke_mm) for g in fingers], p.drive)
        tables = [depth_table(g, obj.radius_mm, obj.centre_mm) for g in fingers]
        width = max(t.shape[1] for t in tables)
        self._depth = np.zeros((n, MAX_PHALANGES, width + 1))
        for f, t in enumerate(tables):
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
        self._pad = series_table(self.obj, PAD_N_MM)
        self._distal = series_table(self.obj, 1.0 / (1.0 / PAD_N_MM + 1.0 / DIP_SPRING_N_MM))
        self._damping = self.obj.impact_s_per_mm * p.contact.damping_scale
        self._sensors = FilmSensors((n, MAX_PHALANGES), p.sensor, rng)
        m = p.motion
        self._motion = m.hold_n_mm > 0
        self._hold = _oscillator(m.hold_n_mm, m.mass_kg, m.damping_ratio) if self._motion else (0.0, 0.0)
        self._motion_mass = m.mass_kg * KG_TO_N_S2_PER_MM
        b = p.bounce
        self._flexes = b.flex_n_mm > 0
        self._flex = _oscillator(b.flex_n_mm, b.mass_kg, b.damping_ratio) if self._flexes else (0.0, 0.0)
        self._flex_mass = b.mass_kg * KG_TO_N_S2_PER_MM
        self.object_shift_mm = np.zeros(n)  # away from each finger
        self._shift_v = np.zeros(n)
        self.wander_mm = np.zeros(n)
        self.flex_mm = np.zeros(n)
        self._flex_v = np.zeros(n)
        self._prev_depth = np.zeros((n, MAX_PHALANGES))
        self._relax_state = np.zeros((n, MAX_PHALANGES))
        self.contact_n = np.zeros((n, MAX_PHALANGES))
        self.faults = np.full((n, MAX_PHALANGES), "ok", dtype=object)
        self.time_s = 0.0

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    def depth(self, x_mm: np.ndarray) -> np.ndarray:
        """Signed geometric penetration (n, 3) of each phalanx for linkage positions x."""
        pos = np.maximum(x_mm, 0.0) / X_STEP_MM
        i0 = np.minimum(pos.astype(int), self._depth.shape[2] - 2)
        table = self._depth_and_slope[self._rows, i0]  # (n, 2, 3): depth at i0, slope to i0 + 1
        return table[:, 0] + table[:, 1] * (pos - i0)[:, None]

    def _physics(self, u: np.ndarray) -> None:
        load = self.contact_n.sum(axis=1)
        self.cylinders.step(u, PHYSICS_DT_S, load)
        shift = self.contact_offset_mm + self.wander_mm - self.object_shift_mm - self.flex_mm
        d = np.maximum(self.depth(self.cylinders.finger_mm) + shift[:, None], 0.0)
        elastic = np.interp(d, _GRID, self._pad, left=0.0)
        dip = self._dip_rows
        elastic[dip, 2] = np.interp(d[dip, 2], _GRID, self._distal, left=0.0)
        rate = (d - self._prev_depth) * (1.0 / PHYSICS_DT_S)
        self._prev_depth = d
        o = self.obj
        self._relax_state += (PHYSICS_DT_S / o.relax_s) * (elastic - self._relax_state)
        f = hunt_crossley(elastic, rate, self._damping) - o.relax * self._relax_state
        self.contact_n = np.where(d > 0, np.maximum(f, 0.0), 0.0)
        finger_n = self.contact_n.sum(axis=1)
        dt = PHYSICS_DT_S
        if self._motion or self._flexes:
            # the contact's Hunt–Crossley damping acts on the object's and the finger's motion too:
            # taken implicitly (with their own damping), else a hard squeeze makes the step unstable
            contact_c = self._damping * np.where(d > 0, elastic, 0.0).sum(axis=1)
            own = contact_c * (self._shift_v + self._flex_v)  # what finger_n already holds of it
            drive = finger_n + own
        if self._motion:
            k, c = self._hold
            push = drive - drive.mean()
            m = self._motion_mass
            self._shift_v = (self._shift_v + dt * (push - k * self.object_shift_mm) / m) / (
                1.0 + dt * (c + contact_c) / m
            )
            self.object_shift_mm += dt * self._shift_v
        if self._flexes:
            k, c = self._flex
            m = self._flex_mass
            self._flex_v = (self._flex_v + dt * (drive - k * self.flex_mm) / m) / (
                1.0 + dt * (c + contact_c) / m
            )
            self.flex_mm += dt * self._flex_v
        self.time_s += dt
        self._sensors.update(self.time_s, self.contact_n)

    def _wander(self, dt_s: float) -> None:
        """The object's slow drift in the hand: an Ornstein–Uhlenbeck process per finger."""
        m = self.plant.motion
        if m.wander_mm <= 0:
            return
        decay = math.exp(-dt_s / m.wander_s)
        noise = self._rng.normal(0.0, 1.0, self.n_fingers) * m.wander_mm * math.sqrt(1.0 - decay * decay)
        self.wander_mm = decay * self.wander_mm + noise

    def step(self, u_mm: np.ndarray, dt_s: float = CONTROL_DT_S) -> Readings:
        """Hold the commands for one control period, integrate at 1 kHz, return what sensors read."""
        u = np.asarray(u_mm, dtype=float)
        steps = max(1, round(dt_s / PHYSICS_DT_S))
        self._wander(dt_s)
        if self._at_rest(u):  # an open hand commanded open: every step would leave it as it is
            for _ in range(steps):
                self.time_s += PHYSICS_DT_S
                self._sensors.update(self.time_s, self.contact_n)
        else:
            for _ in range(steps):
                self._physics(u)
        return self.read()

    def _at_rest(self, u: np.ndarray) -> bool:
        return not (u.any() or self.cylinders.x.any() or self.contact_n.any() or self._relax_state.any()
                    or self._prev_depth.any() or self.flex_mm.any() or self.object_shift_mm.any())  # fmt: skip

    def read(self) -> Readings:
        pressures = self._sensors.read(self.faults)
        pressures[~self._dip, 2] = 0.0
        return Readings(self.cylinders.reading(), pressures)

    def truth_force_n(self) -> np.ndarray:
        """Per finger, the force the object really feels (proximal + middle + distal)."""
        return self.contact_n.sum(axis=1)
