from __future__ import annotations

from common.mcap_io import DEFAULT_ZSTD_LEVEL
from common.service import ServiceConfig


class RecorderConfig(ServiceConfig):
    rate_hz: float = 50.0  # how often the queue is written out
    key_expr: str = ""  # what to record; "": every stream of the table on this rig
    out: str = "runs/recording-{time}.mcap"  # {time} = start time, {rig} = the rig
    flush_interval_s: float = 0.5
    zstd_level: int = DEFAULT_ZSTD_LEVEL  # of the chunks (common/mcap_io.py says why 1)  # a SIGKILLed recorder loses at most about this much
    clock_period_s: float = 2.0  # record every live service's clock offset this often (0: never)
    # also write the channels viewers draw (common/viewer.py: sEMG RMS, the robot's 3D scene,
    # fingertip force arrows, service logs), as the live view sends them
    viewer_channels: bool = True
