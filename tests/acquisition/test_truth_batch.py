"""Truth is batched on the bus and read back sample by sample (common/messages/truth.py)."""

from __future__ import annotations

import msgspec
import pytest

from common import streams
from common.errors import UserError
from common.messages import ArmTruth, BadMessage, HandTruth, Header, encode, unframe
from common.testing import FakeBus, run_steps
from services.acquisition.config import AcquisitionConfig
from services.acquisition.service import AcquisitionService
from services.acquisition.truth_batch import TruthBatcher


def _arm(t: int) -> ArmTruth:
    return ArmTruth(header=Header(stamp_ns=t), joint_rad=[t * 1e-9] * 7, phase=f"p{t}")


def test_a_batch_carries_its_samples_in_order_and_reads_back_as_they_were() -> None:
    batcher = TruthBatcher(3)
    sent = [_arm(t) for t in (10, 20, 30, 40)]
    out = [batcher.add("truth/arm", m) for m in sent]
    assert out[:2] == [None, None] and out[3] is None
    batch = msgspec.msgpack.decode(unframe(encode(out[2])), type=ArmTruth)  # as a receiver gets it
    assert batch.header.stamp_ns == 30, "the header is the newest sample's: the message is fresh"
    got = batch.samples()
    assert [m.header.stamp_ns for m in got] == [10, 20, 30]
    assert [m.joint_rad for m in got] == [m.joint_rad for m in sent[:3]]
    assert [m.phase for m in got] == ["p10", "p20", "p30"]
    ((stream, rest),) = batcher.flush()
    assert stream == "truth/arm" and [m.header.stamp_ns for m in rest.samples()] == [40]
    assert batcher.flush() == []


def test_a_recording_made_before_batching_reads_the_same() -> None:
    old = b'{"type":"HandTruth","header":{"stamp_ns":5},"gesture":"power","force_n":3.0}'  # as recorded
    (h,) = msgspec.json.decode(old, type=HandTruth).samples()
    assert (h.header.stamp_ns, h.gesture, h.force_n) == (5, "power", 3.0)


def test_a_nan_in_an_earlier_sample_is_refused() -> None:
    batch = TruthBatcher(2)
    batch.add("truth/arm", _arm(1))
    bad = ArmTruth(header=Header(stamp_ns=2), joint_rad=[0.0] * 7)
    joined = batch.add("truth/arm", bad)
    joined.earlier[0].joint_rad[3] = float("nan")
    with pytest.raises(BadMessage):
        joined.check()


def test_the_service_publishes_a_tenth_of_the_truth_messages_and_every_sample() -> None:
    bus = FakeBus(service="acquisition")
    svc = AcquisitionService(AcquisitionConfig(wait_for_subscriber_s=0), bus)
    svc.start()
    bus.clock.ns = svc.t0_ns  # the source keeps time from its start
    run_steps(svc, 1.005)
    svc.stop()
    arm = bus.published(streams.TRUTH_ARM)
    hand = bus.published(streams.TRUTH_HAND)
    imu = bus.published(streams.IMU_FRAME)
    stamps = [s.header.stamp_ns for m in hand for s in m.samples()]
    assert len(hand) == len(arm) <= len(imu) // 10 + 1
    assert stamps == sorted(stamps) and len(stamps) == len(imu), "every 10 ms sample, once"
    assert {len(m.earlier) for m in hand[:-1]} == {9}


def test_a_batch_below_one_is_a_user_error() -> None:
    svc = AcquisitionService(
        AcquisitionConfig(truth_batch=0, wait_for_subscriber_s=0), FakeBus(service="acquisition")
    )
    with pytest.raises(UserError, match="truth_batch"):
        svc.start()
