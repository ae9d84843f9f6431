from __future__ import annotations

from typing import Literal

import msgspec

from common.service import ServiceConfig
from common.world.operator import SyntheticConfig


class LslConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    emg_stream: str = "myolink-emg"  # LSL stream name of the sEMG outlet
    imu_stream_prefix: str = "myolink-imu-"  # + segment name; missing IMU streams are skipped
    resolve_timeout_s: float = 10.0
    # LSL finds streams by multicast; "machine" keeps that on this host (loopback only),
    # "link"/"site" reach the lab network (set it when the amplifier runs on another PC)
    resolve_scope: Literal["machine", "link", "site"] = "machine"


class AcquisitionConfig(ServiceConfig):
    rate_hz: float = 0.0  # loop rate; 0 = emg_rate_hz / block_size
    source: Literal["synthetic", "dataset", "mcap", "lsl"] = "synthetic"
    # 5 samples = 5 ms at 1 kHz: the oldest sample of a block waits ≤ 5 ms (the hand tracker's
    # 30 ms feature window dominates anyway) while the message rate stays at 200/s instead of 1000/s.
    block_size: int = 5
    emg_rate_hz: float = 1000.0  # synthetic rate; for a dataset, resample to this (0 = the file's rate)
    imu_rate_hz: float = 100.0
    # synthetic source: the IMUs sample with each block's last sEMG sample (a shared trigger), so
    # an IMU sample leaves at once instead of with the block after it (false: IMU frame k at
    # k / imu_rate_hz, up to a block later than its sample)
    imu_on_block_end: bool = True
    # every segment's IMU sampled at one instant goes out as one `sensors/imus` message (ImuFrame)
    # instead of four `sensors/imu/<segment>`: every message costs its publisher and each receiver
    # tens of µs, and four in a row hold the last back. false: the per-segment streams (IMUs that
    # are separate devices). The synthetic source and mcap replay (a per-segment recording's
    # samples joined per instant) follow it; LSL's per-segment inlets stay per segment.
    imu_frames: bool = True
    synthetic: SyntheticConfig = msgspec.field(default_factory=SyntheticConfig)
    dataset: str = ""  # folder of interchange .npz recordings, or one file
    mcap: str = ""  # a myolink recording: its sensors/** and truth/** are republished
    speed: float = 1.0
    loop: bool = True
    n_channels: int = 0  # a dataset/live stream must have this many channels (0 = any)
    nan_policy: Literal["error", "zero"] = (
        "error"  # files: refuse or zero; live NaNs are always zeroed + flagged
    )
    publish_truth: bool = True
    # truth samples per truth/** message (common/messages/truth.py): a receiver pays per message,
    # not per byte, and nothing reads truth live; 1 sends every 10 ms sample on its own
    truth_batch: int = 10
    # dataset: > 0 publishes each recording's force as a fraction of its own strongest grip (0 at
    # its 5th percentile, 1 at its peak: the TCN's target, common.dataset.normalised_force) times
    # this, so a chain's output in N is scored on the same scale; 0: the recording's own units
    truth_force_scale_n: float = 0.0
    # synthetic source: undelivered data it keeps when the process is starved of CPU; older
    # samples are skipped and counted, as a live amplifier's buffer would lose them (0: keep all)
    max_backlog_ms: float = 200.0
    wait_for_subscriber_s: float = 5.0
    lsl: LslConfig = msgspec.field(default_factory=LslConfig)
