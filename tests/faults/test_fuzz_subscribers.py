"""Every service's every input, fuzzed on a real process: random bytes, valid msgpack of the wrong
schema, and extreme values. Zero crashes; every bad payload counted in health; nothing NaN out."""

from __future__ import annotations

import math
import random
import time

import msgspec
import numpy as np
import pytest
import zenoh

from common import keys, streams
from common.messages import (
    CalibrationCue,
    EmgBlock,
    HandIntent,
    Health,
    ImuFrame,
    ImuReading,
    ImuSample,
    JointTarget,
    NDArray,
    encode,
    frame,
)
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration
INF, NAN = float("inf"), float("nan")

INPUTS = {  # service → (stream, messages that must be rejected, extreme but valid messages)
    "robot": [
        (streams.JOINT_TARGET, [JointTarget(joint_rad=[NAN] * 7), JointTarget(joint_rad=[0.0] * 6),
                             JointTarget(joint_rad=[INF] * 7)], [JointTarget(joint_rad=[1e6] * 7)]),
        (streams.HAND_INTENT, [HandIntent(gesture="power", force_n=NAN), HandIntent(gesture="fist", force_n=1.0),
                            HandIntent(gesture="power", force_n=-1.0)], [HandIntent(gesture="power", force_n=1e12)]),
    ],
    "prosthesis": [
        (streams.HAND_INTENT, [HandIntent(gesture="pinch", force_n=INF)], [HandIntent(gesture="pinch", force_n=1e12)]),
    ],
    "arm_tracker": [
        (streams.IMU.at("hand"), [ImuSample(segment="hand", quat_wxyz=[NAN, 0, 0, 1]),
                            ImuSample(segment="hand", quat_wxyz=[1e300, 0, 0, 0])], []),
        (streams.IMU_FRAME, [ImuFrame(readings=[ImuReading(segment="hand", quat_wxyz=[NAN, 0, 0, 1])]),
                             ImuFrame(readings=[]),
                             ImuFrame(readings=[ImuReading(segment="hand", quat_wxyz=[1, 0, 0, 0], acc_m_s2=[INF] * 3)])],
         [ImuFrame(readings=[ImuReading(segment="hand", quat_wxyz=[1, 0, 0, 0], gyro_rad_s=[1e30] * 3)])]),
        (streams.CUE, [], [CalibrationCue(posture=10**9)]),
    ],
    "hand_tracker": [
        (streams.EMG, [EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(np.full((5, 8), np.nan, np.float32)))],
         [EmgBlock(rate_hz=1000.0, samples=NDArray.from_numpy(np.full((5, 8), 3e38, np.float32)))]),
    ],
}  # fmt: skip


@pytest.mark.parametrize("service", list(INPUTS))
def test_fuzzed_inputs_are_counted_and_never_crash_the_service(service, hub, trained_models, tmp_path):
    models = trained_models
    alive = alive_set(hub)
    outputs: list = []
    hub.bus.subscribe(streams.ROBOT_STATE, outputs.append)
    hub.bus.subscribe(streams.PROSTHESIS_STATE, outputs.append)
    extra = [f'hand_tracker.gesture_model="{models / "gesture.json"}"',
             f'hand_tracker.force_model="{models / "force.json"}"']  # fmt: skip
    proc = hub.spawn(service, *extra, log=tmp_path / f"{service}.log")
    wait_until(lambda: service in alive, 30, f"{service} alive")

    def rejected() -> int:
        answers = hub.bus.ask(service, "status", timeout_s=2)
        return (
            sum(v for k, v in answers[0]["counters"].items() if k.startswith("rejected.")) if answers else -1
        )

    base = rejected()
    rng = random.Random(11)
    expected_bad = 0
    for stream, bad, extreme in INPUTS[service]:
        raw = hub.bus.session.declare_publisher(
            keys.key(hub.rig, stream.name), congestion_control=zenoh.CongestionControl.BLOCK
        )
        payloads = [rng.randbytes(rng.randint(0, 400)) for _ in range(2000)]
        payloads += [frame(msgspec.msgpack.encode(Health(service="x", status="ok"))),  # the wrong schema
                     frame(msgspec.msgpack.encode({"type": type(bad[0] if bad else extreme[0]).__name__}))]  # fmt: skip
        payloads += [encode(m) for m in bad]
        expected_bad += len(payloads)
        for p in payloads:
            raw.put(p)
        pub = hub.bus.publisher(stream)
        for m in extreme * 20:
            pub.put(m)
            time.sleep(0.005)
        raw.undeclare()
    wait_until(lambda: rejected() - base == expected_bad, 30, f"{expected_bad} bad payloads counted")
    time.sleep(0.5)
    assert proc.poll() is None, (tmp_path / f"{service}.log").read_text()[-2000:]
    for out in outputs:  # whatever the service published stayed finite
        values = [
            *getattr(out, "joint_rad", []),
            getattr(out, "desired_force_n", 0.0),
            *getattr(out, "target_n", []),
        ]
        assert all(math.isfinite(v) for v in values)
    assert stop(proc) == 0
