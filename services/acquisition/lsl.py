"""Live hardware through Lab Streaming Layer: an sEMG inlet and optional IMU inlets.

LSL's clock-offset correction (`proc_clocksync | proc_dejitter`) maps the outlet's time stamps
onto our LSL clock, which is CLOCK_MONOTONIC like ours; the remaining offset between the two is
measured once at start. Live NaN samples are zeroed and the block flagged: a NaN is never
published as a number.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator

import numpy as np

from common import streams
from common.arm_model import SEGMENTS
from common.clock import now_ns
from common.errors import UserError
from common.messages import EmgBlock, Header, ImuSample, NDArray
from services.acquisition.blocks import Out, sanitize
from services.acquisition.config import AcquisitionConfig

LSL_CFG = """[ports]
IPv6 = disable
[multicast]
ResolveScope = {scope}
[log]
level = -2
"""


def configure_lsl(scope: str) -> None:
    """Write an lsl_api.cfg for the scope and point liblsl at it (before pylsl is imported)."""
    if "LSLAPICFG" in os.environ:
        return
    path = os.path.join(tempfile.gettempdir(), f"myolink-lsl-{scope}.cfg")
    with open(path, "w") as f:
        f.write(LSL_CFG.format(scope=scope))
    os.environ["LSLAPICFG"] = path


class LslSource:
    name = "lsl"

    def __init__(self, cfg: AcquisitionConfig) -> None:
        configure_lsl(cfg.lsl.resolve_scope)
        import pylsl

        self.pylsl = pylsl
        self.cfg = cfg
        self.finished = False
        self.nan_zeroed = 0
        flags = pylsl.proc_clocksync | pylsl.proc_dejitter
        found = pylsl.resolve_byprop("name", cfg.lsl.emg_stream, timeout=cfg.lsl.resolve_timeout_s)
        if not found:
            raise UserError(
                f"no LSL stream named {cfg.lsl.emg_stream!r} within {cfg.lsl.resolve_timeout_s} s "
                f"(scope {cfg.lsl.resolve_scope}); is the amplifier's outlet running?"
            )
        info = found[0]
        if cfg.n_channels and info.channel_count() != cfg.n_channels:
            raise UserError(
                f"LSL stream {cfg.lsl.emg_stream!r} has {info.channel_count()} channels, the config expects {cfg.n_channels}"
            )
        self.rate_hz = info.nominal_srate() or cfg.emg_rate_hz
        self.emg_inlet = pylsl.StreamInlet(info, max_buflen=10, processing_flags=flags)
        self.emg_inlet.open_stream(timeout=cfg.lsl.resolve_timeout_s)
        self.imu_inlets = {}
        for seg in SEGMENTS:
            hits = pylsl.resolve_byprop("name", cfg.lsl.imu_stream_prefix + seg, timeout=0.5)
            if hits:
                inlet = pylsl.StreamInlet(hits[0], max_buflen=10, processing_flags=flags)
                inlet.open_stream(timeout=cfg.lsl.resolve_timeout_s)
                self.imu_inlets[seg] = inlet
        self._pending = np.zeros((0, info.channel_count()), np.float32)
        self._pending_ts = np.zeros(0)
        self.emitted = 0
        self.rejected_imu = 0

    def start(self, t0_ns: int) -> None:
        # LSL's local clock is steady_clock (CLOCK_MONOTONIC on Linux): measure what remains
        self.offset_ns = now_ns() - int(self.pylsl.local_clock() * 1e9)

    def _ns(self, lsl_ts: float) -> int:
        return int(lsl_ts * 1e9) + self.offset_ns

    def due(self, now_ns: int) -> Iterator[Out]:
        samples, stamps = self.emg_inlet.pull_chunk(timeout=0.0)
        if samples:
            self._pending = np.concatenate([self._pending, np.asarray(samples, np.float32)])
            self._pending_ts = np.concatenate([self._pending_ts, np.asarray(stamps)])
        bs = self.cfg.block_size
        while len(self._pending) >= bs:
            block, n_bad = sanitize(self._pending[:bs])
            self.nan_zeroed += n_bad
            yield (
                streams.EMG,
                EmgBlock(
                    header=Header(stamp_ns=self._ns(self._pending_ts[bs - 1])),
                    rate_hz=self.rate_hz,
                    samples=NDArray.from_numpy(block),
                    first_index=self.emitted,
                    source=f"lsl:{self.cfg.lsl.emg_stream}",
                    flags=["nan_samples_zeroed"] if n_bad else [],
                ),
            )
            self.emitted += bs
            self._pending, self._pending_ts = self._pending[bs:], self._pending_ts[bs:]
        for seg, inlet in self.imu_inlets.items():
            rows, ts = inlet.pull_chunk(timeout=0.0)
            for row, t in zip(rows, ts, strict=False):
                q = np.asarray(row[:4], dtype=float)
                norm = np.linalg.norm(q)
                if not np.all(np.isfinite(row)) or abs(norm - 1.0) > 0.05:
                    self.rejected_imu += 1
                    continue
                extra = {}
                if len(row) >= 7:
                    extra["gyro_rad_s"] = [float(v) for v in row[4:7]]
                if len(row) >= 10:
                    extra["acc_m_s2"] = [float(v) for v in row[7:10]]
                yield (
                    streams.IMU.at(seg),
                    ImuSample(
                        header=Header(stamp_ns=self._ns(t)),
                        segment=seg,
                        quat_wxyz=(q / norm).tolist(),
                        **extra,
                    ),
                )
