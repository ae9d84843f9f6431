from __future__ import annotations

import msgspec

from common.service import ServiceConfig


class ViewConfig(ServiceConfig):
    rate_hz: float = 50.0  # how often queued messages are forwarded
    host: str = "127.0.0.1"  # the Foxglove WebSocket server; 0.0.0.0 to watch from another machine
    port: int = 8765  # 0: any free port (the log and health say which)
    key_expr: str = ""  # "": every stream of its rig, by name (what a secured router lets it read)
    max_rate_hz: float = 50.0  # per channel, the newest message: a browser does not need 1 kHz; 0: all
    # streams sent whole, every message in order (events, and the scene's occasional geometry)
    unthinned: list[str] = msgspec.field(
        default_factory=lambda: ["log/", "protocol/", "robot/scene", "clock/"]
    )
