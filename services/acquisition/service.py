"""Acquisition: publishes `sensors/emg`, `sensors/imus` (or `sensors/imu/<segment>`) and `truth/**` from one source."""

from __future__ import annotations

from common import streams
from common.bus import Publisher
from common.clock import now_ns
from common.errors import UserError
from common.messages import SEGMENTS, ArmTruth, EmgBlock, HandTruth, ImuFrame, ImuSample, Message
from common.service import Service
from common.streams import Stream
from services.acquisition.config import AcquisitionConfig
from services.acquisition.sources import make_source
from services.acquisition.truth_batch import TruthBatcher


class AcquisitionService(Service[AcquisitionConfig]):
    name = "acquisition"
    config_type = AcquisitionConfig

    def loop_rate_hz(self) -> float:
        """One wake-up per block at the source's own rate (a 200 Hz Myo recording played at its
        rate: fs / block_size), never below 200/block_size."""
        c = self.config
        fs = getattr(getattr(self, "source", None), "fs", 0.0) or c.emg_rate_hz
        return c.rate_hz or max(fs, 200.0) / c.block_size

    def loop_anchor_ns(self) -> int | None:
        """Wake when a block's last sample is due, where the source says when (the synthetic
        operator) and a tick is one block: a loop started at an arbitrary phase held each block
        back by up to a period (1.2 ms p50 sEMG and 5.3 ms IMU lag, 2026-12-22)."""
        due = getattr(self.source, "first_block_due_ns", None)
        if due is None or abs(self.loop_rate_hz() * self.config.block_size - self.source.fs) > 1e-6:
            return None
        return due

    def start(self) -> None:
        self.source = make_source(self.config)
        self._pubs: dict[str, Publisher] = {}
        if self.config.truth_batch < 1:
            raise UserError(f"acquisition.truth_batch must be at least 1, got {self.config.truth_batch}")
        self._truth = TruthBatcher(self.config.truth_batch)
        emg = self._pub(streams.EMG)
        wait = self.config.wait_for_subscriber_s
        if wait > 0 and not emg.wait_matched(wait):
            self.log.warning("nobody subscribes %s after %.1f s: publishing anyway", emg.key, wait)
        self.t0_ns = now_ns()
        self.source.start(self.t0_ns)
        if getattr(self.source, "watches", False):  # the closed-loop operator's eyes
            self.bus.subscribe(streams.ROBOT_STATE, lambda m: self.source.see(m, now_ns()), trace=False)
            self.bus.subscribe(
                streams.TARGET, lambda m: self.source.show(m, now_ns()), trace=False, sporadic=True
            )
        self.emg_samples = 0
        self.imu_samples = 0
        self._lag_sum_ns = 0
        self._lag_max_ns = 0
        self._emg_blocks = 0
        self._skipped = 0

    def _pub(self, stream: Stream) -> Publisher:
        pub = self._pubs.get(stream.name)
        if pub is None:
            pub = self._pubs[stream.name] = self.bus.publisher(stream)
        return pub

    def step(self, now: int) -> None:
        for stream, msg in self.source.due(now):
            pub = self._pub(stream)
            if isinstance(msg, bytes):
                pub.put_encoded(msg)
                continue
            if isinstance(msg, ArmTruth | HandTruth):
                msg = self._truth.add(stream.name, msg)
                if msg is None:
                    continue
            self._account(msg, now)
            pub.put(msg)
        skipped = getattr(self.source, "skipped", 0)
        if skipped > self._skipped:
            self.bus.counters.add("samples_skipped", skipped - self._skipped)
            self.log.warning("starved of CPU: skipped %d samples to keep real time", skipped - self._skipped)
            self._skipped = skipped
        if self.source.finished:
            self.log.info("source %s finished", self.source.name)
            self.finished = True

    def stop(self) -> None:
        for name, msg in self._truth.flush():  # the last, part-filled batch of truth
            self._pubs[name].put(msg)

    def _account(self, msg: Message, now: int) -> None:
        if isinstance(msg, EmgBlock):
            if msg.flags:
                self.bus.counters.add("emg_blocks_repaired")
            self.emg_samples += msg.samples.shape[0]
            lag = now - msg.header.stamp_ns  # how late the block left after its newest sample
            self._lag_sum_ns += lag
            self._lag_max_ns = max(self._lag_max_ns, lag)
            self._emg_blocks += 1
        elif isinstance(msg, ImuFrame):
            self.imu_samples += len(msg.readings)
        elif isinstance(msg, ImuSample):
            self.imu_samples += 1

    def gauges(self) -> dict[str, float]:
        elapsed = max((now_ns() - self.t0_ns) / 1e9, 1e-9)
        return {
            "emg_rate_hz": self.emg_samples / elapsed,
            "imu_rate_hz": self.imu_samples / len(SEGMENTS) / elapsed,
            "emg_publish_lag_us_mean": self._lag_sum_ns / max(self._emg_blocks, 1) / 1e3,
            "emg_publish_lag_us_max": self._lag_max_ns / 1e3,
        }
