"""The prosthesis as a real process: force tracking from hand intents, limits, mode switch,
stale intent, sensor faults."""

from __future__ import annotations

import time

import numpy as np
import pytest

from common import streams
from common.messages import HandIntent, ProsthesisState
from tests.procs import alive_set, stop, wait_until

pytestmark = pytest.mark.integration


def test_prosthesis_tracks_intent_force_clamps_switches_modes_and_holds_when_stale(hub, tmp_path):
    states: list[ProsthesisState] = []
    hub.bus.subscribe(streams.PROSTHESIS_STATE, states.append)
    alive = alive_set(hub)
    proc = hub.spawn("prosthesis", 'prosthesis.object="sponge"', log=tmp_path / "prosthesis.log")
    wait_until(lambda: "prosthesis" in alive, 20, "prosthesis alive")
    intents = hub.bus.publisher(streams.HAND_INTENT)

    def send(force: float, seconds: float, gesture: str = "power") -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            intents.put(HandIntent(gesture=gesture, force_n=force))
            time.sleep(0.01)

    def status() -> dict:
        answers = hub.bus.ask("prosthesis", "status", timeout_s=2)
        return answers[0] if answers else {}

    send(10.0, 4.0)  # power grasp at 10 N: 2 N per finger
    last = states[-50:]
    assert all(p == "track" for p in last[-1].phases)
    truth = np.array([s.true_force_n for s in last])
    assert np.allclose(last[-1].target_n, 2.0)
    assert np.abs(truth.mean(axis=0) - 2.0).max() < 0.3, truth.mean(axis=0)
    assert last[-1].applied_ns > 0 and last[-1].header.origin  # the intent's trace reaches the hand

    n = len(states)
    send(100.0, 1.5)  # 20 N per finger: past the sponge's 8 N limit
    assert max(max(s.target_n) for s in states[n:]) == pytest.approx(8.0)
    assert any("target_clamped" in s.flags for s in states[n:])
    assert max(max(s.true_force_n) for s in states[n:]) < 8.0 * 1.1  # never crushed

    answer = hub.bus.ask("prosthesis", "mode", {"mode": "pid"})[0]
    assert answer["mode"] == "pid"
    assert "error" in hub.bus.ask("prosthesis", "mode", {"mode": "bogus"})[0]
    n = len(states)
    send(10.0, 1.0)
    assert {s.mode for s in states[n + 5 :]} == {"pid"}

    before = status()["counters"].get("rejected.invalid", 0)
    intents.put(HandIntent(gesture="power", force_n=float("nan")))
    intents.put(HandIntent(gesture="power", force_n=-3.0))
    wait_until(
        lambda: status()["counters"].get("rejected.invalid", 0) == before + 2, 5, "bad intents counted"
    )

    send(10.0, 1.0)
    held_target = states[-1].target_n
    time.sleep(1.0)  # intent goes stale: keep the grip as it is
    stale = states[-20:]
    assert {s.hand_mode for s in stale} == {"hold"}
    assert stale[-1].target_n == held_target
    assert min(min(s.true_force_n) for s in stale) > 1.0
    wait_until(lambda: status().get("status") == "degraded", 5, "degraded while stale")

    send(10.0, 1.0)
    hub.bus.ask("prosthesis", "sensor_fault", {"finger": "index", "phalanx": 1, "kind": "saturated"})
    send(10.0, 0.5)
    assert states[-1].phases[1] == "fault" and "sensor_fault" in states[-1].flags
    assert states[-1].phases[2] == "track"  # the other fingers carry on
    assert any("index" in note for note in status()["notes"])

    send(0.0, 1.0, gesture="open")  # release opens every finger, the faulty one too
    assert set(states[-1].phases) == {"open"} and max(states[-1].true_force_n) == 0.0
    assert stop(proc) == 0
