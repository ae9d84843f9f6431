"""Republishes a recording on its original streams (of this rig) at its recorded times."""

from __future__ import annotations

from common import streams
from common.bus import Publisher
from common.clock import now_ns
from common.errors import UserError
from common.messages import Message
from common.playback import Player
from common.service import Service
from common.streams import Stream
from services.replay.config import ReplayConfig


def replayed(name: str) -> Stream:
    """The table's stream for a recorded name; a stream the table does not know (an older
    recording, a benchmark's) is replayed as it was, untyped: its payloads are not re-encoded."""
    try:
        return streams.lookup(name)
    except KeyError:
        return Stream(name, Message, writer="replay")


class ReplayService(Service[ReplayConfig]):
    name = "replay"
    config_type = ReplayConfig

    def start(self) -> None:
        if not self.config.file:
            raise UserError("replay needs a file: myolink replay FILE.mcap")
        c = self.config
        self.player = Player(c.file, speed=c.speed, restamp=c.restamp, exclude=tuple(c.exclude), loop=c.loop)
        self.player.start(now_ns() + int(c.start_delay_s * 1e9))
        self._publishers: dict[str, Publisher] = {}

    def step(self, now: int) -> None:
        for stream, payload in self.player.due(now):
            pub = self._publishers.get(stream)
            if pub is None:
                pub = self._publishers[stream] = self.bus.publisher(replayed(stream))
            pub.put_encoded(payload)
        if self.player.finished:
            if self.player.error:
                self.log.warning("%s ends early: %s", self.player.path, self.player.error)
            self.log.info("replayed %d messages from %s", self.player.played, self.player.path)
            self.finished = True

    def gauges(self) -> dict[str, float]:
        return {"replayed": float(self.player.played)}
