"""TLS, authentication and ACL through a real router process (loopback; certificates made here)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from common import streams
from common.bus import Bus, BusConfig
from common.messages import HandIntent, JointTarget, RobotState
from common.security import init_credentials, password_file
from common.supervisor import free_loopback_port
from tests.procs import REPO, stop, wait_until

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def credentials(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("credentials")
    init_credentials(out, ["localhost", "127.0.0.1"], days=1)
    return out


@pytest.fixture
def router(credentials, tmp_path):
    port = free_loopback_port()
    argv = [sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
            "--credentials", str(credentials), "--listen", f"tls/127.0.0.1:{port}", "--rig", "sec"]  # fmt: skip
    log = open(tmp_path / "router.log", "wb")  # noqa: SIM115  (closed with the process)
    proc = subprocess.Popen(argv, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    endpoint = f"tls/127.0.0.1:{port}"
    deadline = time.monotonic() + 15
    while True:  # wait until a legitimate client gets in
        try:
            client(endpoint, credentials, "ctl").close()
            break
        except ConnectionError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise AssertionError((tmp_path / "router.log").read_text()) from None
            time.sleep(0.2)
    yield endpoint, port
    stop(proc)


def client(endpoint: str, credentials: Path | None, user: str, **kw) -> Bus:
    cfg = BusConfig(mode="client", connect=[endpoint], credentials_dir=str(credentials or ""), **kw)
    return Bus(cfg, rig="sec", service=user)


def test_clients_without_valid_credentials_or_tls_are_refused(router, credentials, tmp_path):
    endpoint, port = router
    with pytest.raises(ConnectionError):
        client(endpoint, None, "robot")  # no credentials, no CA
    wrong = tmp_path / "wrong"
    password_file(wrong, "robot").parent.mkdir(parents=True)
    password_file(wrong, "robot").write_text("not-the-password\n")
    (wrong / "ca.pem").write_bytes((credentials / "ca.pem").read_bytes())
    with pytest.raises(ConnectionError):
        client(endpoint, wrong, "robot")  # right CA, wrong password
    with pytest.raises(ConnectionError):
        client(f"tcp/127.0.0.1:{port}", credentials, "robot")  # plaintext to the TLS port
    client(endpoint, credentials, "robot").close()  # and the real credentials work


def test_acl_lets_only_the_hand_tracker_drive_the_hand_and_only_the_arm_tracker_the_arm(
    router, credentials, tmp_path
):
    endpoint, _ = router
    argv = [sys.executable, "-m", "common.cli", "run", "robot", "--rig", "sec", "--mode", "client",
            "--connect", endpoint, "--set", f'bus.credentials_dir="{credentials}"']  # fmt: skip
    log = open(tmp_path / "robot.log", "wb")  # noqa: SIM115
    robot = subprocess.Popen(argv, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)
    try:
        _drive_attempts(endpoint, credentials)
    finally:
        exit_code = stop(robot)
    assert exit_code == 0


def _drive_attempts(endpoint: str, credentials: Path) -> None:
    states: list[RobotState] = []
    with client(endpoint, credentials, "recorder") as watcher, client(endpoint, credentials, "prosthesis") as intruder, \
         client(endpoint, credentials, "hand_tracker") as hand, client(endpoint, credentials, "ctl") as operator:  # fmt: skip
        watcher.subscribe(streams.ROBOT_STATE, states.append)
        wait_until(lambda: len(states) > 20, 30, "robot state through the router")
        for user_bus in (intruder, watcher):  # authenticated, but no right to these keys
            intents, targets = (
                user_bus.publisher(streams.HAND_INTENT),
                user_bus.publisher(streams.JOINT_TARGET),
            )
            for _ in range(50):
                intents.put(HandIntent(gesture="power", force_n=30.0))
                targets.put(JointTarget(joint_rad=[0.5] * 7))
                time.sleep(0.01)
        time.sleep(0.3)
        status = operator.ask("robot", "status")[0]
        assert status["counters"].get("received", 0) == 0, status["counters"]
        assert {s.gesture for s in states[-20:]} == {"open"} and states[-1].desired_force_n == 0.0
        assert states[-1].arm_mode == "hold"
        legit = hand.publisher(streams.HAND_INTENT)
        for _ in range(50):
            legit.put(HandIntent(gesture="power", force_n=10.0))
            time.sleep(0.01)
        wait_until(
            lambda: states[-1].gesture == "power" and states[-1].desired_force_n > 2.0, 5, "intent applied"
        )
        assert operator.ask("robot", "status", timeout_s=2.0)  # the operator may ask
        assert intruder.ask("robot", "status", timeout_s=1.0) == []  # the prosthesis may not
