"""`myolink up` supervising real service processes."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from common.clock import now_ns
from tests.procs import REPO, read_events, wait_until

pytestmark = pytest.mark.integration


def start_up(tmp_path, duration_s: float, *extra: str) -> tuple[subprocess.Popen, object]:
    events = tmp_path / "events.jsonl"
    argv = [
        sys.executable,
        "-m",
        "common.cli",
        "up",
        "--duration",
        str(duration_s),
        "--json",
        "--no-progress",
        "--no-floor",  # the robot loop's floor: no robot here
        "--events",
        str(events),
        "--services",
        "recorder,loadgen",
        "--set",
        f'up.run_dir="{tmp_path / "run"}"',
        "--rig",
        "uptest",
        *extra,
    ]
    proc = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, events


def first(events, kind: str, service: str, after_ns: int = 0) -> dict | None:
    for e in read_events(events):
        if e["event"] == kind and e["service"] == service and e["stamp_ns"] >= after_ns:
            return e
    return None


def test_up_notices_a_killed_service_at_once_and_a_frozen_one_after_the_lease(tmp_path):
    proc, events = start_up(tmp_path, 30)
    try:
        wait_until(lambda: first(events, "alive", "loadgen"), 30, "loadgen alive")
        pid = first(events, "started", "loadgen")["pid"]
        killed_ns = now_ns()
        os.kill(pid, signal.SIGKILL)
        wait_until(lambda: first(events, "lost", "loadgen", killed_ns), 5, "loadgen lost")
        kill_ms = (first(events, "lost", "loadgen", killed_ns)["stamp_ns"] - killed_ns) / 1e6
        # restarted by the on-failure policy, and alive again
        wait_until(lambda: first(events, "alive", "loadgen", killed_ns), 20, "loadgen alive again")

        rec_pid = first(events, "started", "recorder")["pid"]
        frozen_ns = now_ns()
        os.kill(rec_pid, signal.SIGSTOP)
        wait_until(lambda: first(events, "lost", "recorder", frozen_ns), 10, "frozen recorder lost")
        lost = first(events, "lost", "recorder", frozen_ns)
        freeze_ms = (lost["stamp_ns"] - frozen_ns) / 1e6
        os.kill(rec_pid, signal.SIGCONT)
        print(f"\nliveliness: SIGKILL noticed in {kill_ms:.1f} ms, SIGSTOP noticed in {freeze_ms:.0f} ms")
        # generous bounds, so a loaded CI machine cannot flake; the figures themselves are printed
        assert kill_ms < 500
        assert 500 < freeze_ms < 4000
        assert lost["process_running"] is True, "a frozen process is told apart from a dead one"
    finally:
        proc.send_signal(signal.SIGINT)
        out, _err = proc.communicate(timeout=60)
    summary = json.loads(out)
    assert summary["services"]["loadgen"]["restarts"] == 1
    assert -9 in summary["services"]["loadgen"]["exit_codes"]


def test_up_runs_for_its_duration_and_prints_a_json_summary(tmp_path):
    proc, _ = start_up(tmp_path, 4)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    summary = json.loads(out)
    assert set(summary["services"]) == {"recorder", "loadgen"}
    assert summary["services"]["loadgen"]["counters"]["published"] > 1000
    assert summary["recording"] and os.path.exists(summary["recording"])
    kinds = [e["event"] for e in summary["events"]]
    assert kinds[0] == "up" and kinds[-1] == "down"
    # children were stopped in reverse order: the recorder last, so it saw everything
    exits = [e["service"] for e in summary["events"] if e["event"] == "exited"]
    assert exits == ["loadgen", "recorder"]
