"""SIGTERM to each process ends it promptly (compose and systemd wait a grace period, then
SIGKILL: a service that outlasts it loses its last records and its clean goodbye)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from common.supervisor import free_loopback_port
from tests.procs import REPO, alive_set, wait_until

pytestmark = pytest.mark.integration
SERVICES = ("acquisition", "arm_tracker", "hand_tracker", "robot", "prosthesis", "recorder", "view")
LIMIT_S = 2.0


def time_to_exit(proc: subprocess.Popen) -> float:
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return float("inf")
    return time.monotonic() - t0


def test_every_service_and_the_router_exit_within_2_s_of_sigterm(hub, trained_models, tmp_path):
    alive = alive_set(hub)
    times = {}
    for name in SERVICES:
        extra = [f'hand_tracker.gesture_model="{trained_models / "gesture.json"}"',
                 f'hand_tracker.force_model="{trained_models / "force.json"}"',
                 f'recorder.out="{tmp_path / "rec.mcap"}"', f"view.port={free_loopback_port()}",
                 f'run_dir="{tmp_path}"']  # fmt: skip
        proc = hub.spawn(name, *extra, log=tmp_path / f"{name}.log")
        wait_until(lambda n=name: n in alive, 30, f"{name} alive")
        time.sleep(1.0)  # running, not starting
        times[name] = time_to_exit(proc)
        assert proc.returncode == 0, (name, (tmp_path / f"{name}.log").read_text()[-2000:])
    port = free_loopback_port()
    router = subprocess.Popen([sys.executable, "-m", "common.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"],
                              cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)  # fmt: skip
    time.sleep(2.0)
    times["router"] = time_to_exit(router)
    print("\nSIGTERM → exit (s):", {k: round(v, 2) for k, v in times.items()})
    assert {k: v for k, v in times.items() if v > LIMIT_S} == {}
