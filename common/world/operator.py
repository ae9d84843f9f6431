"""The synthetic operator: a scripted person whose arm and forearm muscles we can measure (pure).

Deterministic for a seed: the data depend on sample indices only, never on wall time, so the
same seed gives the same stream however the service is scheduled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import msgspec
import numpy as np

from common.arm_model import N_JOINTS, SEGMENTS, segment_orientations_many
from common.rotations import axis_rotations, matrix_to_quat_many, rz
from common.world.closed_loop import ClosedLoopConfig, ClosedLoopScript
from common.world.emg import EmgGenerator, EmgModelConfig
from common.world.imu import ImuArray, ImuModelConfig
from common.world.scenario import Scenario, Script, load_scenario

HOLD_SLOPE_N_S = 0.3  # |dF/dt| below this (and F > 1 N) counts as holding a constant force


class SyntheticConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    scenario: str = "reach_grasp_lift"
    seed: int = 0
    # "scripted": plays the scenario; "closed_loop": its calibration phases, then follows the
    # targets of an online test watching the robot (common/world/closed_loop.py)
    operator: Literal["scripted", "closed_loop"] = "scripted"
    closed_loop: ClosedLoopConfig = msgspec.field(default_factory=ClosedLoopConfig)
    loop: bool = True
    tremor_deg: float = 0.2
    torso_sway_deg: float = 2.0
    emg: EmgModelConfig = msgspec.field(default_factory=EmgModelConfig)
    imu: ImuModelConfig = msgspec.field(default_factory=ImuModelConfig)


@dataclass
class ImuFrame:
    index: int  # IMU sample index
    t_s: float
    sensors: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # orientation, gyro, acc
    quat_wxyz: np.ndarray  # (segments, 4) the orientations as an IMU reports them, SEGMENTS order
    q_true: np.ndarray  # (7,) human joint angles, rad
    gesture: str
    force_n: float
    activation: float
    phase: str
    onset_s: float
    fatigue: float


class SyntheticOperator:
    def __init__(
        self, cfg: SyntheticConfig, scenario: Scenario | None = None, imu_phase_s: float = 0.0
    ) -> None:
        """`scenario` overrides cfg.scenario (a protocol built in code, e.g. a training session).
        `imu_phase_s`: when the IMUs take their first sample (frame k at k / rate + phase): a rig
        whose IMU hub is triggered by the amplifier (acquisition's live source) sets it so each
        IMU sample is taken with the last sEMG sample of a block and leaves with it."""
        self.cfg = cfg
        rng = np.random.default_rng(cfg.seed)
        scenario = scenario or load_scenario(cfg.scenario)
        self.closed_loop: ClosedLoopScript | None = None
        self.script: Script | ClosedLoopScript = Script(scenario, loop=cfg.loop)
        self.emg_rate_hz = cfg.emg.rate_hz
        self.imu_rate_hz = cfg.imu.rate_hz
        if not 0.0 <= imu_phase_s < 1.0 / self.imu_rate_hz:
            raise ValueError(f"imu_phase_s must be in [0, one IMU period), got {imu_phase_s}")
        self.imu_phase_s = imu_phase_s
        self.n_channels = cfg.emg.n_channels
        self.emg = EmgGenerator(cfg.emg, np.random.default_rng(rng.integers(1 << 32)))
        self.imus = ImuArray(cfg.imu, np.random.default_rng(rng.integers(1 << 32)))
        self._tremor_rng = np.random.default_rng(rng.integers(1 << 32))
        self._tremor = np.zeros(N_JOINTS)
        self._torso_yaw = float(rng.uniform(-np.pi, np.pi))
        self.emg_index = 0
        self.imu_index = 0
        self._last_activation = 0.0
        if cfg.operator == "closed_loop":  # drawn last: the scripted operator's streams stay as they were
            self.closed_loop = ClosedLoopScript(
                cfg.closed_loop, scenario, np.random.default_rng(rng.integers(1 << 32))
            )
            self.script = self.closed_loop

    @property
    def mounts(self) -> dict[str, np.ndarray]:
        """The true sensor-to-link rotations X (for scoring a calibration)."""
        return self.imus.mounts

    def torso(self, t: float) -> np.ndarray:
        """The torso's orientation at time t: a fixed heading and a slow sway."""
        return self.torso_many(np.array([t]))[0]

    def advance(self, n: int) -> tuple[np.ndarray, list[ImuFrame]]:
        """The next n sEMG samples (n, C) and the IMU frames that fall within them."""
        fs = self.emg_rate_hz
        i0 = self.emg_index
        t = (i0 + np.arange(n)) / fs
        if self.closed_loop is not None:
            self.closed_loop.update(i0 / fs)  # what it sees now decides what it does motor_delay_s on
        script = self.script
        # one evaluation for three time sets: ahead (EMG leads force), now, and 50 ms back (slope)
        both = script.evaluate(np.concatenate([t + self.cfg.emg.electromechanical_delay_s, t, t - 0.05]))
        lead_force, force_now, force_before = both.force_n[:n], both.force_n[n : 2 * n], both.force_n[2 * n :]
        gestures = [script.scenario.phases[k].gesture for k in both.phase_index[:n]]
        slope = np.abs(force_now - force_before) / 0.05
        holding = (force_now > 1.0) & (slope < HOLD_SLOPE_N_S)
        samples, activation = self.emg.generate(i0, gestures, lead_force, holding)
        self.emg_index += n
        first = self.imu_index
        self._imu_index_to(self.emg_index)
        frames = self._imu_frames(np.arange(first, self.imu_index), activation, i0)
        return samples, frames

    def skip(self, n: int) -> None:
        """Jump n sEMG samples ahead without synthesising them (and the IMU frames within them):
        what a live amplifier's bounded buffer loses when its reader falls behind."""
        self.emg_index += n
        self._imu_index_to(self.emg_index)

    def imu_time_s(self, k: int | np.ndarray) -> float | np.ndarray:
        """When IMU frame k is sampled, on the operator's clock (0 = its first sEMG sample)."""
        return k / self.imu_rate_hz + self.imu_phase_s

    def _imu_index_to(self, emg_index: int) -> None:
        """Move past every IMU frame sampled before sEMG sample `emg_index`."""
        t_end = emg_index / self.emg_rate_hz
        while self.imu_time_s(self.imu_index) < t_end:
            self.imu_index += 1

    def torso_many(self, t_s: np.ndarray) -> np.ndarray:
        """`torso` at each of n times: (n, 3, 3), the same products (and bits) as one at a time."""
        sway = np.deg2rad(self.cfg.torso_sway_deg)
        pitch = [sway * math.sin(0.2 * 2 * math.pi * t) for t in t_s.tolist()]
        roll = [0.5 * sway * math.sin(0.13 * 2 * math.pi * t) for t in t_s.tolist()]
        return rz(self._torso_yaw) @ axis_rotations("y", pitch) @ axis_rotations("x", roll)

    def _imu_frames(self, ks: np.ndarray, activation: np.ndarray, i0: int) -> list[ImuFrame]:
        """The IMU frames of sample indices ks, synthesised together: one script evaluation, one
        pass of rotations and one of the IMU model for all of them (per-frame numpy calls on
        3×3 arrays cost ~30 % of acquisition's CPU)."""
        if not len(ks):
            return []
        t_s = self.imu_time_s(ks)
        states = self.script.evaluate(t_s)
        sigma = np.deg2rad(self.cfg.tremor_deg)
        kicks = self._tremor_rng.standard_normal((len(ks), N_JOINTS))
        tremor = np.empty((len(ks), N_JOINTS))
        for row, kick in enumerate(kicks):  # a first-order filter: each frame's from the last
            self._tremor += 0.3 * (sigma * kick - self._tremor)
            tremor[row] = self._tremor
        q = states.q + tremor
        measured, gyro, acc = self.imus.measure_many(t_s, segment_orientations_many(self.torso_many(t_s), q))
        quats = matrix_to_quat_many(measured.reshape(-1, 3, 3)).reshape(len(ks), len(SEGMENTS), 4)
        phases = self.script.scenario.phases
        last = len(activation) - 1
        frames = []
        for row, (k, tk) in enumerate(zip(ks.tolist(), t_s.tolist(), strict=True)):
            phase = phases[int(states.phase_index[row])]
            j = round(tk * self.emg_rate_hz) - i0
            frames.append(
                ImuFrame(
                    index=k,
                    t_s=tk,
                    sensors={
                        seg: (measured[row, i], gyro[row, i], acc[row, i]) for i, seg in enumerate(SEGMENTS)
                    },
                    quat_wxyz=quats[row],
                    q_true=q[row],
                    gesture=phase.gesture,
                    force_n=float(states.force_n[row]),
                    activation=float(activation[min(max(j, 0), last)]),
                    phase=phase.name,
                    onset_s=self.script.onset_s(tk),
                    fatigue=self.emg.fatigue,
                )
            )
        return frames
