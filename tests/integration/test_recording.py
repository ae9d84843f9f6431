"""Recorder, replay and latency tooling with real processes over real zenoh and real MCAP files."""

from __future__ import annotations

import os
import random
import signal
import time

import msgspec
import pytest
import zenoh

from common import keys
from common.clock import now_ns
from common.latency import analyse
from common.mcap_io import McapReader, verify
from common.messages import frame
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration


def test_recorder_keeps_every_message_of_a_1khz_publisher_for_15s(hub, tmp_path):
    alive = alive_set(hub)
    out = tmp_path / "rec.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{out}"', log=tmp_path / "recorder.log")
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    gen = hub.spawn("loadgen", "loadgen.rate_hz=1000", log=tmp_path / "loadgen.log")
    time.sleep(15)
    assert stop(gen) == 0
    time.sleep(0.5)
    assert stop(rec) == 0
    rep = verify(out)
    probe = rep.channels[keys.key("test", "test/probe")]
    print(
        f"\n15 s at 1 kHz: {probe.count} messages, lost {probe.lost}, seq {probe.first_seq}..{probe.last_seq}"
    )
    assert rep.complete, rep.error
    assert probe.first_seq == 0, "the source waits for its subscriber, so nothing is sent into the void"
    assert probe.lost == 0 and probe.duplicates == 0 and probe.restarts == 0
    assert probe.count == probe.last_seq + 1
    # how many ticks a loaded machine manages is a benchmark figure, not a test: only sanity here
    assert probe.count > 7_500


def test_sigkilled_recorder_leaves_a_file_with_everything_older_than_one_second(hub, tmp_path):
    alive = alive_set(hub)
    out = tmp_path / "killed.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{out}"')
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    hub.spawn("loadgen", "loadgen.rate_hz=1000")
    time.sleep(6)
    kill_ns = now_ns()
    os.kill(rec.pid, signal.SIGKILL)
    rec.wait(5)
    reader = McapReader(out)
    msgs = [m for m in reader.messages() if m.key.endswith("test/probe")]
    rep = reader.report
    assert not rep.complete and rep.error, "a killed recorder leaves no footer"
    last_mono = msgs[-1].log_time_ns - rep.wall_minus_monotonic_ns
    lost_s = (kill_ns - last_mono) / 1e9
    print(
        f"\nSIGKILL: {len(msgs)} messages read back, newest {lost_s * 1e3:.0f} ms before the kill ({rep.error})"
    )
    assert lost_s < 1.0
    seqs = [m.sequence for m in msgs]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), "no hole in what was read back"


def test_recorder_counts_10000_garbage_payloads_and_keeps_recording(hub, tmp_path):
    alive = alive_set(hub)
    out = tmp_path / "garbage.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{out}"')
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    raw = hub.bus.session.declare_publisher(
        keys.key(hub.rig, "sensors/emg"), congestion_control=zenoh.CongestionControl.BLOCK
    )
    rng = random.Random(3)
    time.sleep(0.5)
    for _ in range(10_000):
        raw.put(rng.randbytes(rng.randint(0, 200)))
    for bad in ({"type": "EmgBlock"}, {"type": "NoSuchMessage"}, [1, 2, 3]):
        raw.put(frame(msgspec.msgpack.encode(bad)))

    def rejected() -> int:
        answers = hub.bus.ask("recorder", "status", timeout_s=2)
        counters = answers[0]["counters"] if answers else {}
        return sum(v for k, v in counters.items() if k.startswith("rejected.")) if answers else -1

    wait_until(lambda: rejected() == 10_003, 30, "all 10 003 bad payloads counted")
    assert rec.poll() is None, "the recorder is still running"
    assert stop(rec) == 0
    rep = verify(out)
    assert rep.complete
    assert keys.key(hub.rig, "sensors/emg") not in rep.channels, "nothing bad was written"


def recorded(hub) -> int:
    """Messages the hub's recorder has written so far (its status over ctl)."""
    answers = hub.bus.ask("recorder", "status", timeout_s=2)
    return answers[0]["counters"].get("written", 0) if answers else 0


def test_replay_republishes_bit_identical_payloads_with_original_sequence(hub, tmp_path):
    alive = alive_set(hub)
    first, second = tmp_path / "first.mcap", tmp_path / "second.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{first}"')
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    gen = hub.spawn("loadgen", "loadgen.rate_hz=500", "loadgen.payload_shape=[8, 10]")
    # a count, not a fixed sleep: on a loaded machine the generator may take seconds to start
    wait_until(lambda: recorded(hub) > 1500, 30, "1500 messages recorded")
    stop(gen)
    time.sleep(0.3)
    stop(rec)
    wait_until(lambda: "recorder" not in alive, 10, "first recorder gone")
    rec2 = hub.spawn("recorder", f'recorder.out="{second}"')
    wait_until(lambda: "recorder" in alive, 20, "second recorder alive")
    replay = hub.spawn("replay", f'replay.file="{first}"', "replay.speed=2.0")
    assert replay.wait(30) == 0
    time.sleep(0.3)
    stop(rec2)

    def probes(path):
        return [m.decode() for m in McapReader(path).messages() if m.key.endswith("test/probe")]

    a, b = probes(first), probes(second)
    assert len(b) == len(a) > 1000
    assert [m.header.seq for m in a] == [m.header.seq for m in b]
    assert all(x.payload.data == y.payload.data for x, y in zip(a, b, strict=True))
    # replayed at 2x: the recorded span halves
    span = lambda ms: ms[-1].header.stamp_ns - ms[0].header.stamp_ns  # noqa: E731
    assert span(b) == pytest.approx(span(a) / 2, rel=0.05)


def test_latency_report_has_per_hop_figures(hub, tmp_path):
    alive = alive_set(hub)
    out = tmp_path / "lat.mcap"
    rec = hub.spawn("recorder", f'recorder.out="{out}"')
    wait_until(lambda: "recorder" in alive, 20, "recorder alive")
    gen = hub.spawn("loadgen", "loadgen.rate_hz=1000")
    wait_until(
        lambda: recorded(hub) > 2500, 30, "2500 messages recorded"
    )  # on a loaded machine, not a fixed sleep
    stop(gen)
    time.sleep(0.3)
    stop(rec)
    result = analyse(out)
    s = result["streams"]["test/probe"]
    assert s["end_to_end_ms"]["n"] > 2000
    assert [h["service"] for h in s["hops"]] == ["loadgen"]
    assert 0 < s["to_recorder_ms"]["p50"] < s["end_to_end_ms"]["max"] + 1e-9
