"""Publishes one Probe of seeded random values per tick; the backbone's tests count what arrives."""

from __future__ import annotations

import numpy as np

from common import streams
from common.messages import Header, NDArray, Probe
from common.service import Service
from services.loadgen.config import LoadgenConfig


class LoadgenService(Service[LoadgenConfig]):
    name = "loadgen"
    config_type = LoadgenConfig

    def start(self) -> None:
        self._pub = self.bus.publisher(streams.lookup(self.config.stream))
        self._rng = np.random.default_rng(self.config.seed)
        if self.config.wait_for_subscriber_s > 0 and not self._pub.wait_matched(
            self.config.wait_for_subscriber_s
        ):
            self.log.warning(
                "no subscriber on %s after %.1f s: publishing anyway",
                self._pub.key,
                self.config.wait_for_subscriber_s,
            )

    def step(self, now: int) -> None:
        values = self._rng.standard_normal(self.config.payload_shape).astype(np.float32)
        self._pub.put(Probe(header=Header(stamp_ns=now), payload=NDArray.from_numpy(values)))
