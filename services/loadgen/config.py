from __future__ import annotations

import msgspec

from common.service import ServiceConfig


class LoadgenConfig(ServiceConfig):
    rate_hz: float = 1000.0
    stream: str = "test/probe"
    payload_shape: list[int] = msgspec.field(default_factory=lambda: [8, 1])  # float32 values per message
    seed: int = 0
    wait_for_subscriber_s: float = 5.0  # hold the first message until someone listens (0 = don't wait)
