"""The live view as a real process: zenoh streams in, Foxglove WebSocket channels out."""

from __future__ import annotations

import asyncio
import json
import time

import numpy as np
import pytest

from common import keys, streams
from common.messages import EmgBlock, HandIntent, NDArray
from common.supervisor import free_loopback_port
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration


async def advertised_topics(port: int, want: set[str], timeout_s: float = 10.0) -> set[str]:
    import websockets

    topics: set[str] = set()
    async with websockets.connect(
        f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"]
    ) as ws:
        deadline = time.monotonic() + timeout_s
        while not want <= topics and time.monotonic() < deadline:
            raw = await asyncio.wait_for(ws.recv(), timeout=timeout_s)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") == "advertise":
                    topics |= {c["topic"] for c in msg["channels"]}
    return topics


def test_view_forwards_streams_to_foxglove_channels_named_like_the_recording(hub, tmp_path):
    alive = alive_set(hub)
    port = free_loopback_port()
    proc = hub.spawn("view", f"view.port={port}", log=tmp_path / "view.log")
    wait_until(lambda: "view" in alive, 20, "view alive")
    emg, intent = hub.bus.publisher(streams.EMG), hub.bus.publisher(streams.HAND_INTENT)
    for _ in range(100):
        emg.put(EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(np.ones((5, 8), np.float32))))
        intent.put(HandIntent(gesture="power", force_n=3.0))
        time.sleep(0.01)
    want = {
        keys.key(hub.rig, streams.EMG.name),
        keys.key(hub.rig, streams.HAND_INTENT.name),
        keys.key(hub.rig, "view/emg"),
    }
    topics = asyncio.run(advertised_topics(port, want))
    assert want <= topics, topics
    status = hub.bus.ask("view", "status")[0]
    assert status["counters"]["forwarded"] > 0 and status["counters"].get("thinned", 0) > 0  # 100 Hz → 50 Hz
    assert stop(proc) == 0
