"""The synthetic source as a live device: blocks leave on time, and a starved reader skips ahead."""

from __future__ import annotations

import pytest

from common import streams
from common.messages import EmgBlock, ImuFrame, ImuSample
from common.rate import RateLoop
from common.testing import FakeBus
from services.acquisition.config import AcquisitionConfig
from services.acquisition.service import AcquisitionService
from services.acquisition.sources import SyntheticSource

T0 = 1_000_000_000
MS = 1_000_000


def collect(src: SyntheticSource, now_ns: int) -> tuple[list[EmgBlock], list[ImuFrame | ImuSample]]:
    blocks, imus = [], []
    for stream, msg in src.due(now_ns):
        if stream == streams.EMG:
            blocks.append(msg)
        elif stream in (streams.IMU_FRAME, streams.IMU.at("hand")):  # a frame, or the hand's own stream
            imus.append(msg)
    return blocks, imus


@pytest.mark.parametrize("on_block_end", [True, False])
def test_blocks_leave_when_due_contiguous_with_the_imu_frames_they_cover(on_block_end):
    src = SyntheticSource(AcquisitionConfig(imu_on_block_end=on_block_end))
    src.start(T0)
    assert src.first_block_due_ns == T0 + 4 * MS
    blocks, imus = [], []
    for ms in range(0, 1000, 5):  # a loop at 200 Hz, one second
        b, i = collect(src, T0 + ms * MS)
        blocks += b
        imus += i
        assert all(blk.header.stamp_ns <= T0 + ms * MS for blk in b)  # never ahead of its time
        assert all(s.header.stamp_ns <= T0 + ms * MS for s in i)
        if on_block_end:  # an IMU sample is taken with a block's last sEMG sample, and leaves with it
            assert {s.header.stamp_ns for s in i} <= {blk.header.stamp_ns for blk in b}
    assert [b.first_index for b in blocks] == list(range(0, 1000, 5))[: len(blocks)]
    assert len(blocks) == 199  # sample 999 is due at 999 ms: the last block leaves at 1000 ms
    # each IMU frame (100 Hz) leaves with the block that covers its time
    assert len(imus) == 100
    first = 4 if on_block_end else 0
    assert [s.header.stamp_ns for s in imus] == [T0 + (10 * k + first) * MS for k in range(100)]
    assert src.skipped == 0


def test_a_starved_reader_skips_to_the_newest_data_and_counts_it():
    src = SyntheticSource(AcquisitionConfig(max_backlog_ms=200.0))
    src.start(T0)
    collect(src, T0 + 100 * MS)
    before = src.emitted
    blocks, imus = collect(src, T0 + 1100 * MS)  # a second without CPU
    assert src.skipped > 0 and src.skipped % 5 == 0
    assert blocks[0].first_index == before + src.skipped
    assert [b.first_index for b in blocks] == list(range(blocks[0].first_index, src.emitted, 5))
    assert len(blocks) == 1  # only the newest block is left
    newest = blocks[-1].header.stamp_ns
    assert T0 + 1100 * MS - newest < 5 * MS
    # no IMU frame from the skipped span; the stream goes on at 100 Hz afterwards
    assert all(s.header.stamp_ns >= T0 + 1090 * MS for s in imus)
    skipped, resumed_at = src.skipped, src.emitted
    more, imus = [], []
    for ms in range(1105, 1305, 5):  # the reader keeps up again
        b, i = collect(src, T0 + ms * MS)
        more += b
        imus += i
    assert src.skipped == skipped
    assert [b.first_index for b in more] == list(range(resumed_at, src.emitted, 5))
    assert len(imus) == 20


def test_no_backlog_limit_delivers_every_sample():
    src = SyntheticSource(AcquisitionConfig(max_backlog_ms=0.0))
    src.start(T0)
    blocks, imus = collect(src, T0 + 1000 * MS)
    assert src.skipped == 0 and len(blocks) == 200 and len(imus) == 100


def test_a_calibration_cue_inside_a_skipped_stretch_is_still_sent():
    """Calibration posture 0 ends at 3 s (its cue is due at 2.9 s). A reader starved from 2.5 s
    to 3.5 s skips those samples, and the cue with them, unless the skip sends it."""
    src = SyntheticSource(AcquisitionConfig())
    src.start(T0)
    cues = []
    for ms in [*range(0, 2500, 5), *range(3500, 8500, 5)]:  # nothing between 2.5 and 3.5 s
        cues += [msg for stream, msg in src.due(T0 + ms * MS) if stream == streams.CUE]
    assert src.skipped > 0
    assert [c.posture for c in cues] == [0, 1]  # posture 1's cue is due at 6.9 s
    assert 2.9e9 <= cues[0].header.stamp_ns - T0 < 3.0e9  # stamped when it was due


def test_the_service_wakes_when_a_block_is_due_so_it_leaves_without_waiting():
    svc = AcquisitionService(AcquisitionConfig(wait_for_subscriber_s=0), FakeBus(service="acquisition"))
    svc.start()
    loop = RateLoop(svc.loop_rate_hz(), svc.loop_anchor_ns())
    # every deadline is a block's last-sample time: t0 + 4 ms + k * 5 ms
    assert (loop.next_deadline_ns - svc.t0_ns) % loop.period_ns == 4 * MS
    # a dataset or a loop rate of its own keeps its free phase
    other = AcquisitionService(
        AcquisitionConfig(wait_for_subscriber_s=0, rate_hz=100.0), FakeBus(service="acquisition")
    )
    other.start()
    assert other.loop_anchor_ns() is None
