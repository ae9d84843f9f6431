from __future__ import annotations

from common.mcap_io import DEFAULT_ZSTD_LEVEL
from common.service import ServiceConfig


class RecorderConfig(ServiceConfig):
    # how often the queue is written out: 10 Hz, not 50, as the wake-ups cost ~0.5 % of a core idle
    # (docs/results.md, 2026-12-18 evening); a SIGKILL still loses < flush_interval_s + 0.1 s
    rate_hz: float = 10.0
    key_expr: str = ""  # what to record; "": every stream of the table on this rig
    out: str = "runs/recording-{time}.mcap"  # {time} = start time, {rig} = the rig
    flush_interval_s: float = 0.5  # a SIGKILLed recorder loses at most about this much
    zstd_level: int = DEFAULT_ZSTD_LEVEL  # of the chunks (common/mcap_io.py says why 1)
    clock_period_s: float = 2.0  # record every live service's clock offset this often (0: never)
    # also write the channels viewers draw (common/viewer.py: sEMG RMS, the robot's 3D scene,
    # fingertip force arrows, service logs), as the live view sends them
    viewer_channels: bool = True
