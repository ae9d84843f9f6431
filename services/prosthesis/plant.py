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
from services.prosthesis.objects import _GRID, SoftObject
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


def _segment_distance(p: list[float], a: list[float], b: list[float]) -> float:
    """Distance of p from the segment a–b, in plain floats with numpy's operations in its order
    (dot, clip, norm): the depth tables hold 5 × 3 × 1600 of them, built at every start."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * abx + (p[1] - a[1]) * aby) / (abx * abx + aby * aby)
    t = min(max(t, 0.0), 1.0)
    dx, dy = p[0] - (a[0] + t * abx), p[1] - (a[1] + t * aby)
    return math.sqrt(dx * dx + dy * dy)


@lru_cache(maxsize=64)
def depth_table(finger: FingerGeometry, radius_mm: float, centre_mm: tuple[float, float]) -> np.ndarray:
    """(3, n) signed penetration (mm, < 0: a gap) of each phalanx's palmar surface into a circular
    section, for x = 0, 0.01, … stroke."""
    xs = np.arange(0.0, finger.stroke_mm + X_STEP_MM / 2, X_STEP_MM)
    centre = [float(v) for v in centre_mm]
    out = np.full((MAX_PHALANGES, len(xs)), -DEEP_GAP_MM)
    for i, x in enumerate(xs.tolist()):
        for j, (a, b) in enumerate(phalanx_segments(finger, joint_angles(finger, x))):
            out[j, i] = (
                radius_mm + finger.thickness_mm / 2 - _segment_distance(centre, a.tolist(), b.tolist())
            )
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
        self._dips = self._dip.tolist()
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
        self._flex_params = (
            _oscillator(b.flex_n_mm, b.mass_kg, b.damping_ratio) if self._flexes else (0.0, 0.0)
        )
        self._flex_mass = b.mass_kg * KG_TO_N_S2_PER_MM
        # the 1 kHz state, per finger in plain floats: numpy's per-call cost on 5 × 3 values was
        # most of the physics (docs/results.md, 2026-12-18 afternoon); the same operations in the
        # same order, so the figures are unchanged
        self._shift = [0.0] * n  # the object's shift away from each finger
        self._shift_v = [0.0] * n
        self._wander = [0.0] * n
        self._flex = [0.0] * n
        self._flex_v = [0.0] * n
        self._prev = [[0.0] * MAX_PHALANGES for _ in range(n)]
        self._relax = [[0.0] * MAX_PHALANGES for _ in range(n)]
        self._contact = [[0.0] * MAX_PHALANGES for _ in range(n)]
        self._tables = self._depth_and_slope.tolist()  # [finger][stroke step] → (depths, slopes)
        self._last_step = self._depth.shape[2] - 2
        self._grid = _GRID.tolist()
        self._pad_list, self._distal_list = self._pad.tolist(), self._distal.tolist()
        self._offsets = self.contact_offset_mm.tolist()
        self.faults = np.full((n, MAX_PHALANGES), "ok", dtype=object)
        self.time_s = 0.0

    @property
    def n_fingers(self) -> int:
        return len(self.fingers)

    @property
    def contact_n(self) -> np.ndarray:
        """(fingers, 3) true contact force of each phalanx (N)."""
        return np.array(self._contact)

    @property
    def object_shift_mm(self) -> np.ndarray:
        """How far the object has moved away from each finger (mm)."""
        return np.array(self._shift)

    @property
    def wander_mm(self) -> np.ndarray:
        return np.array(self._wander)

    @property
    def flex_mm(self) -> np.ndarray:
        return np.array(self._flex)

    def depth(self, x_mm: np.ndarray) -> np.ndarray:
        """Signed geometric penetration (n, 3) of each phalanx for linkage positions x."""
        pos = np.maximum(x_mm, 0.0) / X_STEP_MM
        i0 = np.minimum(pos.astype(int), self._depth.shape[2] - 2)
        table = self._depth_and_slope[self._rows, i0]  # (n, 2, 3): depth at i0, slope to i0 + 1
        return table[:, 0] + table[:, 1] * (pos - i0)[:, None]

    def _physics(self, u: list[float], steps: int = 1) -> None:
        """`steps` 1 ms steps under the same commands: cylinders, contacts, the object's and the
        fingers' motion, sensors. The loop's constants are looked up once per call (100 Hz), not
        once per 1 ms step."""
        dt = PHYSICS_DT_S
        per_s = 1.0 / PHYSICS_DT_S
        o = self.obj
        relax_gain, relax, damping = dt / o.relax_s, o.relax, self._damping
        moving, flexes = self._motion, self._flexes
        moves = moving or flexes
        grid, pad, distal, last = self._grid, self._pad_list, self._distal_list, self._last_step
        tables, offsets, dips = self._tables, self._offsets, self._dips
        contacts, prevs, relaxes = self._contact, self._prev, self._relax
        shifts, shift_vs, flexs, flex_vs, wander = (
            self._shift,
            self._shift_v,
            self._flex,
            self._flex_v,
            self._wander,
        )
        n = len(contacts)
        hold_k, hold_c = self._hold
        hold_m = self._motion_mass
        flex_k, flex_c = self._flex_params
        flex_m = self._flex_mass
        sensors = self._sensors
        step_cylinders = self.cylinders.step_all
        for _ in range(steps):
            fingers = step_cylinders(u, dt, [c[0] + c[1] + c[2] for c in contacts])
            drive, contact_c = [], []
            for f in range(n):
                c = contacts[f]
                finger = fingers[f]
                shift = offsets[f] + wander[f] - shifts[f] - flexs[f]
                pos = (finger if finger > 0.0 else 0.0) / X_STEP_MM  # max/min as expressions: half the cost
                i0 = int(pos)
                i0 = i0 if i0 < last else last
                depths, slopes = tables[f][i0]
                frac = pos - i0
                prev, state, dip = prevs[f], relaxes[f], dips[f]
                finger_n = touching = 0.0
                for j in range(MAX_PHALANGES):
                    d = depths[j] + slopes[j] * frac + shift
                    table = distal if j == 2 and dip else pad
                    if d > 0.0:
                        elastic = _interp(d, grid, table)
                    else:  # no contact: _interp(0.0) is the table's first value, without the call
                        d, elastic = 0.0, table[0]
                    rate = (d - prev[j]) * per_s
                    prev[j] = d
                    state[j] += relax_gain * (elastic - state[j])
                    impact = elastic * (1.0 + damping * rate)  # objects.hunt_crossley, on one value
                    force = (impact if impact > 0.0 else 0.0) - relax * state[j]
                    c[j] = force if d > 0 and force > 0.0 else 0.0
                    finger_n += c[j]
                    touching += elastic if d > 0 else 0.0
                if moves:
                    # the contact's Hunt–Crossley damping acts on the object's and the finger's
                    # motion too: taken implicitly (with their own damping), else a hard squeeze
                    # makes the step unstable; `own` is what finger_n already holds of it
                    contact_c.append(damping * touching)
                    drive.append(finger_n + contact_c[f] * (shift_vs[f] + flex_vs[f]))
            if moving:
                mean = 0.0
                for v in drive:
                    mean += v
                mean /= len(drive)
                for f, v in enumerate(drive):
                    shift_vs[f] = (shift_vs[f] + dt * ((v - mean) - hold_k * shifts[f]) / hold_m) / (
                        1.0 + dt * (hold_c + contact_c[f]) / hold_m
                    )
                    shifts[f] += dt * shift_vs[f]
            if flexes:
                for f, v in enumerate(drive):
                    flex_vs[f] = (flex_vs[f] + dt * (v - flex_k * flexs[f]) / flex_m) / (
                        1.0 + dt * (flex_c + contact_c[f]) / flex_m
                    )
                    flexs[f] += dt * flex_vs[f]
            self.time_s += dt
            if sensors.due(self.time_s):
                sensors.update(self.time_s, np.array(contacts))

    def _drift(self, dt_s: float) -> None:
        """The object's slow drift in the hand: an Ornstein–Uhlenbeck process per finger."""
        m = self.plant.motion
        if m.wander_mm <= 0:
            return
        decay = math.exp(-dt_s / m.wander_s)
        noise = self._rng.normal(0.0, 1.0, self.n_fingers) * m.wander_mm * math.sqrt(1.0 - decay * decay)
        self._wander = (decay * self.wander_mm + noise).tolist()

    def step(self, u_mm: np.ndarray, dt_s: float = CONTROL_DT_S) -> Readings:
        """Hold the commands for one control period, integrate at 1 kHz, return what sensors read."""
        u = np.asarray(u_mm, dtype=float).tolist()
        steps = max(1, round(dt_s / PHYSICS_DT_S))
        self._drift(dt_s)
        if self._at_rest(u):  # an open hand commanded open: every step would leave it as it is
            contact = self.contact_n
            for _ in range(steps):
                self.time_s += PHYSICS_DT_S
                self._sensors.update(self.time_s, contact)
        else:
            self._physics(u, steps)
        return self.read()

    def _at_rest(self, u: list[float]) -> bool:
        return not (any(u) or any(self.cylinders.x) or any(map(any, self._contact)) or any(map(any, self._relax))
                    or any(map(any, self._prev)) or any(self._flex) or any(self._shift))  # fmt: skip

    def read(self) -> Readings:
        pressures = self._sensors.read(self.faults)
        pressures[~self._dip, 2] = 0.0
        return Readings(self.cylinders.reading(), pressures)

    def truth_force_n(self) -> np.ndarray:
        """Per finger, the force the object really feels (proximal + middle + distal)."""
        return self.contact_n.sum(axis=1)


def _interp(x: float, grid: list[float], table: list[float]) -> float:
    """np.interp(x, grid, table, left=0) for one value on the uniform grid `objects._GRID`, with
    numpy's arithmetic (the same result to the bit), without its per-call cost."""
    top = len(grid) - 1
    if x < 0.0:
        return 0.0
    if x >= grid[top]:
        return table[top]
    j = min(int(x * _PER_GRID_MM), top - 1)
    while grid[j] > x:
        j -= 1
    while grid[j + 1] <= x:
        j += 1
    if grid[j] == x:
        return table[j]
    return (table[j + 1] - table[j]) / (grid[j + 1] - grid[j]) * (x - grid[j]) + table[j]


_PER_GRID_MM = (len(_GRID) - 1) / float(_GRID[-1])
