from __future__ import annotations

import msgspec

from common.service import ServiceConfig


class ReplayConfig(ServiceConfig):
    rate_hz: float = 1000.0
    file: str = ""
    speed: float = 1.0  # 2.0 = twice as fast; timing between messages is kept otherwise
    restamp: bool = True  # shift header stamps onto this machine's clock so latency stays meaningful
    exclude: list[str] = msgspec.field(
        default_factory=lambda: ["health/", "alive/", "ctl/"]
    )  # stream prefixes not republished
    start_delay_s: float = 1.0  # let subscribers' routes reach us before the first message
    loop: bool = False
