"""Where sensor data come from. Each source turns "now" into the messages that are due.

Sample times come from a drift-free schedule (start + index / rate), never from counting loop
ticks, so the achieved rate is exact however the loop is scheduled.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Iterator
from types import SimpleNamespace

import numpy as np

from common import streams
from common.arm_model import SEGMENTS
from common.dataset import Recording, list_recordings, load_recording, normalised_force
from common.errors import UserError
from common.messages import (
    ArmTruth,
    CalibrationCue,
    EmgBlock,
    HandTruth,
    Header,
    ImuFrame,
    ImuReading,
    ImuSample,
    NDArray,
    RobotState,
    TrialTarget,
    unframe,
)
from common.playback import Player
from common.world.closed_loop import Goal
from common.world.operator import SyntheticOperator
from services.acquisition.blocks import Out, sanitize, stamp_of
from services.acquisition.config import AcquisitionConfig
from services.acquisition.imu_frames import ImuFrameJoiner, split

GENERATE_AHEAD_S = 0.05  # synthesised this far ahead at once: numpy's per-call cost, amortised


class SyntheticSource:
    """The synthetic operator as a live device: each block leaves when its last sample is due.

    Samples are synthesised GENERATE_AHEAD_S at a time (they depend on their index only, so
    this changes no value) and handed out block by block. Like a live amplifier's bounded buffer,
    the source keeps at most `max_backlog_ms` of undelivered data: a process starved of CPU for
    longer skips ahead (counted as `samples_skipped`) instead of emitting stale data at a pace it
    can never catch up with."""

    name = "synthetic"

    def __init__(self, cfg: AcquisitionConfig) -> None:
        syn = cfg.synthetic
        syn.emg.rate_hz = cfg.emg_rate_hz
        syn.imu.rate_hz = cfg.imu_rate_hz
        self.cfg = cfg
        bs = cfg.block_size
        # the IMU hub samples with each block's last sEMG sample (one trigger, as rigs that
        # synchronise their devices do): both leave at the same wake-up, none waits for the next
        imu_phase_s = (bs - 1) / cfg.emg_rate_hz % (1.0 / cfg.imu_rate_hz) if cfg.imu_on_block_end else 0.0
        self.op = SyntheticOperator(syn, imu_phase_s=imu_phase_s)
        self.fs = cfg.emg_rate_hz
        self.emitted = 0
        self.skipped = 0
        self.finished = False
        self._cued: set[float] = set()
        self._chunk = bs * max(1, round(GENERATE_AHEAD_S * self.fs / bs))
        self._samples = np.zeros((0, self.op.n_channels), np.float32)
        self._frames: collections.deque = collections.deque()
        self._max_backlog = int(cfg.max_backlog_ms * self.fs / 1e3) if cfg.max_backlog_ms > 0 else 0
        self._imu_streams = [streams.IMU.at(seg) for seg in SEGMENTS]

    def start(self, t0_ns: int) -> None:
        self.t0_ns = t0_ns

    @property
    def first_block_due_ns(self) -> int:
        """When the first block's last sample is taken (the next ones follow one block apart)."""
        return stamp_of(self.t0_ns, self.cfg.block_size - 1, self.fs)

    @property
    def watches(self) -> bool:
        """Whether this operator watches the robot and the test's targets (closed loop)."""
        return self.op.closed_loop is not None

    def see(self, state: RobotState, now_ns: int) -> None:
        """The robot's state as it arrives (the operator's eyes; its perception delay is its own)."""
        if self.op.closed_loop is not None:
            self.op.closed_loop.see((now_ns - self.t0_ns) / 1e9, state.joint_rad, state.joint_vel_rad_s,
                                    state.grasp_force_n, state.object_pos_m)  # fmt: skip

    def show(self, target: TrialTarget, now_ns: int) -> None:
        """An online test's target as it arrives (what a person would see on the display)."""
        if self.op.closed_loop is None:
            return
        q = np.zeros(7) if len(target.joint_rad) != 7 else np.asarray(target.joint_rad, dtype=float)
        tol = np.zeros(7) if len(target.tolerance_rad) != 7 else np.asarray(target.tolerance_rad, dtype=float)
        t_s = (now_ns - self.t0_ns) / 1e9
        goal = Goal(trial=target.trial, joint_rad=q, mask=tol > 0, tolerance_rad=tol, gesture=target.gesture,
                    force_n=target.force_n, shown_s=t_s)  # fmt: skip
        self.op.closed_loop.show(t_s, goal)

    def _cue(self, fr) -> Iterator[Out]:
        """Cue the arm tracker 0.1 s before a calibration phase ends (the arm is still by then),
        or a calibration movement's window (from its arrival at the posture to the cue)."""
        phase = self.op.script.scenario.phases[self.op.script.phase_at(fr.t_s)]
        if (phase.calibration is None and phase.window is None) or fr.onset_s in self._cued:
            return
        if fr.t_s >= fr.onset_s + phase.duration_s - 0.1:
            self._cued.add(fr.onset_s)
            stamp = self._frame_stamp(fr)
            if phase.calibration is not None:
                cue = CalibrationCue(
                    header=Header(stamp_ns=stamp), posture=phase.calibration, phase=phase.name
                )
            else:
                cue = CalibrationCue(
                    header=Header(stamp_ns=stamp),
                    posture=-1,
                    phase=phase.name,
                    window=phase.window,
                    window_s=phase.duration_s - phase.move_s - 0.1,
                )
            yield (streams.CUE, cue)

    def _refill(self) -> None:
        samples, frames = self.op.advance(self._chunk)
        self._samples = np.concatenate([self._samples, samples])
        self._frames.extend(frames)

    def _take(self, n: int) -> tuple[np.ndarray, list]:
        """The next n samples and the IMU frames that fall before their end."""
        if len(self._samples) < n:
            self._refill()
        block, self._samples = self._samples[:n], self._samples[n:]
        end = self.emitted + n
        frames = []
        while self._frames and self._sample_of(self._frames[0]) < end:
            frames.append(self._frames.popleft())
        return block, frames

    def _sample_of(self, frame) -> int:
        """The sEMG sample an IMU frame was taken with."""
        return round(frame.t_s * self.fs)

    def _frame_stamp(self, frame) -> int:
        return self.t0_ns + round(frame.t_s * 1e9)

    def _skip_backlog(self, available: int) -> None:
        behind = available - self.emitted
        if not self._max_backlog or behind <= self._max_backlog:
            return
        bs = self.cfg.block_size
        skip = (behind - bs) // bs * bs  # keep the newest block
        buffered = len(self._samples)
        if skip >= buffered:
            self._samples = self._samples[:0]
            self.op.skip(skip - buffered)
        else:
            self._samples = self._samples[skip:]
        self.emitted += skip
        self.skipped += skip
        while self._frames and self._sample_of(self._frames[0]) < self.emitted:
            self._frames.popleft()

    def due(self, now_ns: int) -> Iterator[Out]:
        bs = self.cfg.block_size
        available = int((now_ns - self.t0_ns) * self.fs // 1e9) + 1
        before = self.emitted
        self._skip_backlog(available)
        yield from self._cues_skipped(before, self.emitted)
        while self.emitted + bs <= available:
            samples, frames = self._take(bs)
            last = self.emitted + bs - 1
            yield (
                streams.EMG,
                EmgBlock(
                    header=Header(stamp_ns=stamp_of(self.t0_ns, last, self.fs)),
                    rate_hz=self.fs,
                    samples=NDArray.from_numpy(samples),
                    first_index=self.emitted,
                    source="synthetic",
                ),
            )
            self.emitted += bs
            for fr in frames:
                yield from self._imu(fr)
                yield from self._cue(fr)
        if len(self._samples) < bs:  # the next chunk is made once this wake-up's blocks have left,
            self._refill()  # not between a block's last sample and its send (~1 ms every 50 ms)

    def _cues_skipped(self, start: int, end: int) -> Iterator[Out]:
        """The calibration cues that fell in samples a skip dropped, sent now: a little late, but
        the posture's samples are still the newest the arm tracker has (a starved moment at the
        end of a calibration posture once cost a whole run its calibration)."""
        per_frame = self.fs / self.op.imu_rate_hz
        first = round(self.op.imu_phase_s * self.fs)  # the sample frame 0 was taken with
        for k in range(math.ceil((start - first) / per_frame), math.ceil((end - first) / per_frame)):
            t = self.op.imu_time_s(k)
            yield from self._cue(SimpleNamespace(t_s=t, onset_s=self.op.script.onset_s(t), index=k))

    def _imu(self, fr) -> Iterator[Out]:
        stamp = self._frame_stamp(fr)
        readings = [
            ImuReading(
                segment=seg,
                quat_wxyz=quat.tolist(),
                gyro_rad_s=fr.sensors[seg][1].tolist(),
                acc_m_s2=fr.sensors[seg][2].tolist(),
            )
            for seg, quat in zip(SEGMENTS, fr.quat_wxyz, strict=True)
        ]
        frame = ImuFrame(header=Header(stamp_ns=stamp), readings=readings)
        if self.cfg.imu_frames:
            yield (streams.IMU_FRAME, frame)
        else:
            yield from zip(self._imu_streams, split(frame), strict=True)
        if self.cfg.publish_truth:
            yield (
                streams.TRUTH_ARM,
                ArmTruth(header=Header(stamp_ns=stamp), joint_rad=fr.q_true.tolist(), phase=fr.phase),
            )
            yield (
                streams.TRUTH_HAND,
                HandTruth(
                    header=Header(stamp_ns=stamp),
                    gesture=fr.gesture,
                    force_n=fr.force_n,
                    activation=fr.activation,
                    onset_ns=stamp_of(self.t0_ns, 0, 1.0) + round(fr.onset_s * 1e9),
                    phase=fr.phase,
                ),
            )


def resample(rec: Recording, rate_hz: float) -> tuple[np.ndarray, np.ndarray | None]:
    from fractions import Fraction

    from scipy.signal import resample_poly

    ratio = Fraction(rate_hz / rec.fs).limit_denominator(1000)
    emg = resample_poly(rec.emg.astype(np.float64), ratio.numerator, ratio.denominator, axis=0).astype(
        np.float32
    )
    force = None
    if rec.force is not None:  # the force is a slow, step-held signal: interpolate, don't filter
        t_new = np.arange(emg.shape[0]) / rate_hz
        force = np.interp(t_new, np.arange(len(rec.force)) / rec.fs, rec.force)
    return emg, force


class DatasetSource:
    """Plays interchange recordings one after another at their own rate (or resampled)."""

    name = "dataset"

    def __init__(self, cfg: AcquisitionConfig) -> None:
        self.cfg = cfg
        expect = cfg.n_channels or None
        allow_nan = cfg.nan_policy == "zero"
        # load and check every file up front: a bad file is reported before anything is sent
        self.recordings = [load_recording(p, expect, allow_nan) for p in list_recordings(cfg.dataset)]
        self.finished = False
        self.emitted = 0
        self.nan_zeroed = 0

    def start(self, t0_ns: int) -> None:
        self.t0_ns = t0_ns
        self._rec_index = -1
        self._next_recording(t0_ns)

    def _next_recording(self, start_ns: int) -> None:
        self._rec_index += 1
        if self._rec_index >= len(self.recordings):
            if not self.cfg.loop:
                self.finished = True
                return
            self._rec_index = 0
        rec = self.recordings[self._rec_index]
        rate = self.cfg.emg_rate_hz or rec.fs
        if rate != rec.fs:
            emg, force = resample(rec, rate)
        else:
            emg, force = rec.emg, rec.force
        if force is not None and self.cfg.truth_force_scale_n > 0:
            force = normalised_force(np.asarray(force, dtype=np.float64)) * self.cfg.truth_force_scale_n
        self.rec, self.emg, self.force, self.fs = rec, emg, force, rate
        self.cursor = 0
        self.rec_start_ns = start_ns
        self.truth_index = 0

    def due(self, now_ns: int) -> Iterator[Out]:
        bs = self.cfg.block_size
        while not self.finished:
            elapsed = (now_ns - self.rec_start_ns) * self.cfg.speed
            available = int(elapsed * self.fs // 1e9) + 1
            n = min(bs, len(self.emg) - self.cursor)
            if n <= 0:
                self._next_recording(stamp_of(self.rec_start_ns, len(self.emg), self.fs * self.cfg.speed))
                continue
            if self.cursor + n > available:
                return
            last = self.cursor + n - 1
            block, n_bad = sanitize(self.emg[self.cursor : self.cursor + n])
            stamp = stamp_of(self.rec_start_ns, last, self.fs * self.cfg.speed)
            yield (
                streams.EMG,
                EmgBlock(
                    header=Header(stamp_ns=stamp),
                    rate_hz=self.fs,
                    samples=NDArray.from_numpy(block),
                    first_index=self.emitted,
                    units=self.rec.units or "counts",
                    source=self.rec.name,
                    flags=["nan_samples_zeroed"] if n_bad else [],
                ),
            )
            self.cursor += n
            self.emitted += n
            self.nan_zeroed += n_bad
            yield from self._truth()

    def _truth(self) -> Iterator[Out]:
        """The recording's force at imu_rate_hz, each stamped with its own sample's time (a
        chain's lag is measured against it)."""
        if not self.cfg.publish_truth:
            return
        per = self.fs / self.cfg.imu_rate_hz
        while self.truth_index * per < self.cursor:
            i = int(self.truth_index * per)
            force = float(self.force[i]) if self.force is not None else 0.0
            yield (
                streams.TRUTH_HAND,
                HandTruth(
                    header=Header(stamp_ns=stamp_of(self.rec_start_ns, i, self.fs * self.cfg.speed)),
                    gesture=self.rec.label or "rest",
                    force_n=force,
                    phase=self.rec.name,
                ),
            )
            self.truth_index += 1


class McapSource:
    """Republishes the sensor and truth streams of a myolink recording.

    IMUs go out in the configured form whatever the recording holds: a per-segment recording's
    samples joined into frames (`imu_frames`), a frame recording's split per segment (not)."""

    name = "mcap"

    def __init__(self, cfg: AcquisitionConfig) -> None:
        self.player = Player(cfg.mcap, speed=cfg.speed, include=("sensors/", "truth/"), loop=cfg.loop)
        self.frames = cfg.imu_frames
        self._joiner = ImuFrameJoiner(SEGMENTS)
        self.finished = False

    def start(self, t0_ns: int) -> None:
        self.player.start(t0_ns)

    def due(self, now_ns: int) -> Iterator[Out]:
        for name, payload in self.player.due(now_ns):
            stream = streams.lookup(name)
            if stream.type is ImuSample and self.frames:
                for frame in self._joiner.add(streams.any_decoder.decode(unframe(payload))):
                    yield streams.IMU_FRAME, frame
            elif stream.type is ImuFrame and not self.frames:
                for sample in split(streams.any_decoder.decode(unframe(payload))):
                    yield streams.IMU.at(sample.segment), sample
            else:
                yield stream, payload
        self.finished = self.player.finished
        if self.finished:
            yield from ((streams.IMU_FRAME, f) for f in self._joiner.flush())


def make_source(cfg: AcquisitionConfig):
    if cfg.block_size < 1:
        raise UserError(f"block_size must be at least 1, got {cfg.block_size}")
    if cfg.source == "synthetic":
        return SyntheticSource(cfg)
    if cfg.source == "dataset":
        if not cfg.dataset:
            raise UserError("source 'dataset' needs acquisition.dataset = a folder or .npz file")
        return DatasetSource(cfg)
    if cfg.source == "mcap":
        if not cfg.mcap:
            raise UserError("source 'mcap' needs acquisition.mcap = a recording")
        return McapSource(cfg)
    from services.acquisition.lsl import LslSource

    return LslSource(cfg)
