"""The live view as a real process, checked with Foxglove's own client (`@foxglove/ws-protocol`)
over both subprotocols: channels named like the recording, schemas Foxglove's parser takes, Unix
log times, the configured rate, the newest sample forwarded, the 3D scene and the logs."""

from __future__ import annotations

import json
import subprocess
import threading
import time

import numpy as np
import pytest

from common import keys, streams
from common.messages import EmgBlock, HandIntent, LogRecord, NDArray
from common.messages.robot import BodyPose, RobotScene, Shape
from common.supervisor import free_loopback_port
from tests.interop.node import HERE, node_modules
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration
SECONDS = 4.0


def run_client(port: int, subprotocol: str) -> dict:
    done = subprocess.run(["node", str(HERE / "foxglove_client.js"), f"ws://127.0.0.1:{port}", subprotocol,
                           str(SECONDS)], capture_output=True, text=True, timeout=60)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("subprotocol", ["foxglove.websocket.v1", "foxglove.sdk.v1"])
def test_foxglove_s_client_sees_every_channel_at_its_rate_with_unix_times(subprotocol, hub, tmp_path):
    node_modules()
    alive = alive_set(hub)
    port = free_loopback_port()
    proc = hub.spawn("view", f"view.port={port}", "view.max_rate_hz=50", log=tmp_path / "view.log")
    wait_until(lambda: "view" in alive, 20, "view alive")
    emg, intent = hub.bus.publisher(streams.EMG), hub.bus.publisher(streams.HAND_INTENT)
    scene, logs = hub.bus.publisher(streams.ROBOT_SCENE), hub.bus.publisher(streams.LOG.at("robot"))
    stop_sending = threading.Event()
    sent = {"intent": 0}

    def send() -> None:  # 200 Hz, as the hand path runs
        k = 0
        while not stop_sending.is_set():
            emg.put(EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(np.full((5, 8), k % 7, np.float32))))
            intent.put(HandIntent(gesture="power", force_n=float(k)))
            sent["intent"] = k
            if k % 10 == 0:
                scene.put(RobotScene(bodies=[BodyPose("palm", 0.5, 0.1, 1.0, 1.0, 0.0, 0.0, 0.0)],
                                     shapes=[Shape("palm", "box", [0.1, 0.1, 0.02], [0, 0, 0, 1, 0, 0, 0], [1, 1, 1, 1])],
                                     fingertip_force_n={"index": 2.0}, fingertip_pos_m={"index": [0.5, 0.1, 1.1]}))  # fmt: skip
                logs.put(LogRecord(service="robot", level="WARNING", message=f"line {k}"))
            k += 1
            time.sleep(0.005)

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    try:
        time.sleep(1.0)
        t_wall = time.time_ns()
        got = run_client(port, subprotocol)
    finally:
        stop_sending.set()
        sender.join()
    assert got["errors"] == [] and got["server"] and got["negotiated"] == subprotocol, got
    rig = lambda name: keys.key(hub.rig, name)  # noqa: E731
    want = {rig(streams.EMG.name), rig(streams.HAND_INTENT.name), rig("view/emg"), rig("view/tf"),
            rig("view/scene"), rig("view/log"), rig(streams.ROBOT_SCENE.name)}  # fmt: skip
    assert want <= set(got["channels"]), sorted(got["channels"])
    refused = {
        t: c.get("error")
        for t, c in got["channels"].items()
        if c["schemaEncoding"] == "jsonschema" and not c["parsed"]
    }
    assert refused == {}
    assert got["channels"][rig("view/tf")]["name"] == "foxglove.FrameTransforms"
    assert got["channels"][rig("view/log")]["name"] == "foxglove.Log"
    rate = got["counts"][rig(streams.HAND_INTENT.name)] / SECONDS
    print(
        f"\n{subprotocol}: live rates (Hz):",
        {t.split("/", 2)[2]: round(n / SECONDS, 1) for t, n in got["counts"].items()},
    )
    assert 40 <= rate <= 55, rate  # 200 Hz in, max_rate_hz = 50 out
    first = int(got["first_ns"][rig(streams.HAND_INTENT.name)])
    assert abs(first - t_wall) < 5e9, "log times are Unix time"
    newest = got["last"][rig(streams.HAND_INTENT.name)]["force_n"]
    assert sent["intent"] - newest < 30, (sent["intent"], newest)  # the newest, not a stale one
    assert stop(proc) == 0


def test_the_old_sdk_only_handshake_is_not_what_we_serve(hub, tmp_path):
    """A client offering only an unknown subprotocol is refused with HTTP 400 (the server names
    what it speaks); the two Foxglove subprotocols are tested above."""
    node_modules()
    alive = alive_set(hub)
    port = free_loopback_port()
    proc = hub.spawn("view", f"view.port={port}", log=tmp_path / "view.log")
    wait_until(lambda: "view" in alive, 20, "view alive")
    got = run_client(port, "nonsense.v0")
    assert any("400" in e for e in got["errors"]) or not got["server"], got
    assert stop(proc) == 0
