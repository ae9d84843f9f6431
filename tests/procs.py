"""Helpers for integration tests: real service processes joined to a real zenoh hub session."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from common.bus import Bus, BusConfig
from common.supervisor import free_loopback_port

REPO = Path(__file__).resolve().parent.parent
SHARED_DATA = REPO.parent / "shared" / "data"


class Hub:
    """A zenoh session the test owns; service processes connect to it and mesh through gossip."""

    def __init__(self, rig: str = "test") -> None:
        self.rig = rig
        self.endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
        self.bus = Bus(BusConfig(listen=[self.endpoint]), rig=rig, service="testhub")
        self.procs: list[subprocess.Popen] = []

    def spawn(
        self, service: str, *overrides: str, log: Path | None = None, env: dict | None = None
    ) -> subprocess.Popen:
        argv = [sys.executable, "-m", "common.cli", "run", service, "--rig", self.rig]
        argv += ["--connect", self.endpoint, "--listen", "tcp/127.0.0.1:0"]
        for o in overrides:
            argv += ["--set", o]
        out = open(log, "wb") if log else subprocess.DEVNULL  # noqa: SIM115
        proc = subprocess.Popen(argv, cwd=REPO, stdout=out, stderr=subprocess.STDOUT,
                                env={**os.environ, **env} if env else None)  # fmt: skip
        self.procs.append(proc)
        return proc

    def close(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGCONT)
                p.terminate()
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        self.bus.close()


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def stop(proc: subprocess.Popen, timeout_s: float = 10) -> int:
    """SIGTERM and its exit code; one that outlives `timeout_s` is SIGKILLed (never left running
    after the test) and fails it."""
    proc.terminate()
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        raise AssertionError(f"pid {proc.pid} ignored SIGTERM for {timeout_s} s: killed") from None


def read_events(path: Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def alive_set(hub: Hub) -> set[str]:
    """Services of the hub's rig whose liveliness token is present, kept up to date."""
    alive: set[str] = set()
    hub.bus.watch_alive(lambda svc, up, _t: alive.add(svc) if up else alive.discard(svc))
    return alive


def train_models(out: Path) -> Path:
    """gesture.json and force.json in `out`, from `myolink train` on a synthetic session."""
    for kind in ("gesture", "force"):
        subprocess.run([sys.executable, "-m", "common.cli", "train", kind, "--out", str(out / f"{kind}.json")],
                       cwd=REPO, check=True, capture_output=True, timeout=120)  # fmt: skip
    return out
