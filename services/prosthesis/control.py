"""Per-finger grasp force control: approach, contact, force tracking, release, sensor faults.

Three force laws share one finger life cycle (docs/algorithms.md): LIA + MPC (ours, after Wu & Wu),
admittance control, and LIA + PID. A controller sees only what the real one does: its cylinder
position and its phalanx pressure readings.

Life cycle: `open` (target 0: retract) → `approach` (close at a set speed until a sensor feels the
object) → `track` (the force law) → back to `open` when the target drops to 0. A pressure sensor
that saturates, or a finger that reads exactly zero while pressed past its contact point, puts
the finger in `fault`: it holds its position until released (docs/architecture.md, "Runtime conventions": never crush).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.prosthesis.config import PREDICTORS, CylinderDriveConfig, FilmSensorConfig, PlantConfig
from services.prosthesis.cylinder import CONTROL_DT_S, CylinderSpec
from services.prosthesis.estimation import FilmForceEstimate, StiffnessRls
from services.prosthesis.lia import LiaParams, LinearIterativeApproximator
from services.prosthesis.mpc import CylinderMpc, MpcParams
from services.prosthesis.sensors import FULL_SCALE_N

MODES = ("mpc", "admittance", "pid")
LIMIT_MARGIN = 0.85  # the force laws aim no higher than this share of the object's limit
NO_CLOSER = 0.92  # above this share of the limit a finger may hold or open, never close
RIPPLE_SIGMAS = 2.5  # LIA + MPC at a clamped target keeps this many SDs of its force ripple below the cap
RIPPLE_GAIN = 0.05  # per sensor sample: the ripple's variance is averaged over ~20 samples (0.8 s)


@dataclass
class FingerParams:
    contact_n: float = 0.1  # a reading above this means the object is touched
    approach_mm_s: float = 4.0  # ~40 mm/s at the fingertip
    saturated_samples: int = 3
    zero_samples: int = 5
    zero_margin_mm: float = 0.4  # pressed this far past contact and still reading 0 → sensor fault
    pid: tuple[float, float, float] = (1.6, 4.0, 0.002)  # on the LIA position error (Ki in 1/s, Kd in s)
    admittance_b: float = 0.6  # N·s/mm: virtual damping; x' = (F_r − F)/B through a virtual mass
    admittance_m: float = 0.02  # N·s²/mm
    lia: LiaParams = field(default_factory=LiaParams)
    mpc: MpcParams = field(default_factory=MpcParams)
    # LIA + MPC's predictor: the film's datasheet model (None: the paper's LIA on raw readings)
    # and the online stiffness estimate's forgetting factor per sensor sample
    sensor: FilmSensorConfig | None = None
    stiffness_forget: float = 0.9
    # and the cylinder's identified breakaway (a slow command ramp on the bench finds it): a
    # correction smaller than it gets one period's kick past it, so the servo breaks away and
    # runs on to the correction instead of winding up and slipping past it (stick–slip)
    drive: CylinderDriveConfig | None = None

    @classmethod
    def for_plant(
        cls, plant: PlantConfig, predictor: str = "full", mpc_solver: str = "exact"
    ) -> FingerParams:
        """LIA + MPC's models of its own hand: the film's datasheet and the cylinder's identified
        breakaway; never a trial's draws (stiffness, offsets, sensor gains, noise).

        predictor: "full"; "sensor" (no stiction kick); "paper" (the paper's LIA on raw readings).
        mpc_solver: one of mpc.MPC_SOLVERS ("osqp" reproduces the figures before 2026-12-22).
        """
        if predictor not in PREDICTORS:
            raise ValueError(f"unknown predictor {predictor!r}; expected one of {PREDICTORS}")
        mpc = MpcParams(solver=mpc_solver)
        if predictor == "paper":
            return cls(mpc=mpc)
        return cls(sensor=plant.sensor, drive=plant.drive if predictor == "full" else None, mpc=mpc)


def clamp_target(force_n: float, limit_n: float) -> tuple[float | None, str]:
    """A usable target and why it was changed: NaN → None (keep the last one), < 0 → 0, > limit."""
    if not math.isfinite(force_n):
        return None, "target_nan"
    if force_n < 0:
        return 0.0, "target_negative"
    if force_n > limit_n:
        return limit_n, "target_clamped"
    return force_n, ""


class FingerController:
    def __init__(self, cylinder: CylinderSpec, mode: str = "mpc", limit_n: float = 10.0,
                 params: FingerParams | None = None) -> None:  # fmt: skip
        self.p = params or FingerParams()
        self.cyl = cylinder
        self.limit_n = limit_n
        self.a = cylinder.a(CONTROL_DT_S)
        self.max_step = cylinder.speed_mm_s * CONTROL_DT_S
        self.lia = LinearIterativeApproximator(self.p.lia)
        self.mpc = CylinderMpc(self.a, cylinder.stroke_mm, self.max_step, self.p.mpc)
        self.estimate = FilmForceEstimate(self.p.sensor) if self.p.sensor is not None else None
        self.stiffness = StiffnessRls(self.p.stiffness_forget)
        self.mode = mode
        self.phase = "open"
        self.u = 0.0
        self.x_contact = 0.0
        self.x_d = 0.0
        self._x_prev = 0.0
        self._integral = 0.0
        self._velocity = 0.0
        self._error = 0.0
        self._saturated = self._zero = 0
        self._ripple_var = 0.0  # of the estimated force about its target (N²)
        self.fault = ""

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; expected one of {MODES}")
        self.mode = mode
        self._integral = self._velocity = self._error = 0.0
        self.x_d = self.u

    def step(self, target_n: float, x_mm: float, pressures_n: np.ndarray) -> float:
        """The cylinder command (mm) for this control period."""
        if target_n <= 0.0:
            self.phase, self.fault = "open", ""
            self.u = 0.0
        elif self.phase == "fault":
            pass  # hold the position where the fault was seen, until released
        elif self._sensor_fault(x_mm, pressures_n):
            self.phase = "fault"
            self.u = x_mm
        elif self.phase == "open" or (
            self.phase == "approach" and float(pressures_n.sum()) < self.p.contact_n
        ):
            self.phase = "approach"
            self.u = min(x_mm + self.p.approach_mm_s * CONTROL_DT_S / (1 - self.a), self.cyl.stroke_mm)
        else:
            force = float(pressures_n.sum())
            if self.phase == "approach":  # first contact: the previous position had no force
                self.phase = "track"
                self.x_contact = self._x_prev
                self.lia.reset(self.x_contact)
                self.stiffness.reset(self.x_contact)
                if self.estimate is not None:
                    self.estimate.reset()
                self.u = self.x_d = x_mm
                self._integral = self._velocity = self._error = 0.0
            self.u = self._track(target_n, force, x_mm, pressures_n)
        self._x_prev = x_mm
        return self.u

    def _track(self, target: float, force: float, x: float, pressures: np.ndarray) -> float:
        self.lia.observe(force, x)
        cap = LIMIT_MARGIN * self.limit_n
        if self.mode == "mpc" and self.estimate is not None and target > cap:
            # asked for more than the object takes: stay the force's own ripple below the cap, or
            # the object's shifting (faster than a 25 Hz film sees) carries the peaks past the limit
            cap = max(cap - RIPPLE_SIGMAS * math.sqrt(self._ripple_var), 0.5 * cap)
        target = min(target, cap)
        if self.mode == "mpc" and self.estimate is not None:
            u = self._predictive(target, x, pressures)
        else:
            u = self._law(target, force, x)
        if force > self.limit_n:  # pressing past what the object takes: back off, forget the push
            self._integral = self._velocity = self._error = 0.0
            u = self.x_d = max(min(u, x - self.max_step), 0.0)
        elif force > NO_CLOSER * self.limit_n:  # close to the limit: never close further
            u = min(u, x)
        return u

    def _predictive(self, target: float, x: float, pressures: np.ndarray) -> float:
        """LIA + MPC with the sensor model and the online stiffness: the position for the target
        is the line through the newest aligned (x, F) pair with the estimated local slope."""
        est = self.estimate
        if est.update(pressures, x):
            self.stiffness.observe(est.x_mm, est.force_n)
            self._ripple_var += RIPPLE_GAIN * ((est.force_n - target) ** 2 - self._ripple_var)
        step = self.p.lia.max_step_mm
        x_d = est.x_mm + (target - est.force_n) / self.stiffness.k
        self.x_d = min(max(x_d, x - step), x + step)
        u = self.mpc.solve(x, self.x_d, self.u)
        return self._kick(u, x, est.force_n)

    def _kick(self, u: float, x: float, force: float) -> float:
        """Break the lead screw's stiction for a small correction (see FingerParams.drive)."""
        d = self.p.drive
        at_rest = x == self._x_prev
        if d is None or not at_rest:
            return u
        breakaway = d.stiction_mm + d.stiction_mm_per_n * max(force, 0.0)
        wanted = u - x
        if self.cyl.deadband_mm < abs(wanted) <= breakaway:
            return x + math.copysign(breakaway + self.cyl.deadband_mm, wanted)
        return u

    def _law(self, target: float, force: float, x: float) -> float:
        if self.mode == "admittance":  # M·v' + B·v = F_r − F moves a reference position
            p = self.p
            self._velocity += (
                CONTROL_DT_S * (target - force - p.admittance_b * self._velocity) / p.admittance_m
            )
            self.x_d = float(np.clip(self.x_d + self._velocity * CONTROL_DT_S, 0.0, self.cyl.stroke_mm))
            return self.x_d
        self.x_d = self.lia.predict(target)
        if self.mode == "mpc":
            return self.mpc.solve(x, self.x_d, self.u)
        kp, ki, kd = self.p.pid
        error = self.x_d - x
        self._integral = float(np.clip(self._integral + error * CONTROL_DT_S, -1.0, 1.0))
        derivative = (error - self._error) / CONTROL_DT_S
        self._error = error
        return float(np.clip(x + kp * error + ki * self._integral + kd * derivative, 0.0, self.cyl.stroke_mm))

    def _sensor_fault(self, x: float, pressures: np.ndarray) -> bool:
        p = self.p
        self._saturated = self._saturated + 1 if (pressures >= FULL_SCALE_N * 0.999).any() else 0
        pressed = self.phase == "track" and x > self.x_contact + p.zero_margin_mm
        self._zero = self._zero + 1 if pressed and not pressures.any() else 0
        if self._saturated >= p.saturated_samples:
            self.fault = "sensor_saturated"
        elif self._zero >= p.zero_samples:
            self.fault = "sensor_stuck_zero"
        return bool(self.fault)
