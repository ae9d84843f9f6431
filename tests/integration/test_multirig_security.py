"""One secured router for several rigs (`security init --rigs`, `router --rig a,b`): each rig's
services are users of their own, with their roles' rights on their own rig only. Raw zenoh
sessions (zenoh's own client) attack it; our bus finds its per-rig user by itself."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest
import zenoh

from common import streams
from common.bus import Bus, BusConfig
from common.messages import JointTarget
from common.security import init_credentials, rig_user
from common.supervisor import free_loopback_port
from tests.integration.test_attacks import collect, key, raw, sessions
from tests.procs import REPO, stop, wait_until

pytestmark = pytest.mark.integration
RIGS = ("lab_a", "lab_b")


@pytest.fixture(scope="module")
def two_rigs(tmp_path_factory):
    creds = tmp_path_factory.mktemp("multirig-creds")
    init_credentials(creds, ["127.0.0.1"], users=["robot", "arm_tracker", "ctl"], days=1, rigs=list(RIGS))
    port = free_loopback_port()
    endpoint = f"tls/127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("multirig-router") / "router.log"
    proc = subprocess.Popen([sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
                             "--credentials", str(creds), "--listen", endpoint, "--rig", ",".join(RIGS)],
                            cwd=REPO, stdout=open(log, "wb"), stderr=subprocess.STDOUT)  # noqa: SIM115  # fmt: skip
    deadline = time.monotonic() + 20
    while True:
        try:
            raw(endpoint, creds, rig_user("ctl", RIGS[0])).close()
            break
        except zenoh.ZError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise AssertionError(log.read_text()) from None
            time.sleep(0.2)
    yield endpoint, creds
    stop(proc)


def test_each_rigs_arm_tracker_drives_its_own_robot_and_never_the_other_rigs(two_rigs):
    endpoint, creds = two_rigs
    a, b = RIGS
    users = [rig_user(s, r) for r in (a, b) for s in ("robot", "arm_tracker")]
    with sessions(endpoint, creds, *users) as (robot_a, arm_a, robot_b, arm_b):
        got_a, _sa = collect(robot_a, key("arm/joint_target", a))
        got_b, _sb = collect(robot_b, key("arm/joint_target", b))
        spy, _sp = collect(robot_a, key("arm/joint_target", b))  # rig a's robot listening to rig b
        time.sleep(0.5)
        for _ in range(10):
            arm_a.put(key("arm/joint_target", b), b"x")  # rig a's tracker into rig b
        time.sleep(0.5)
        assert got_b == [] and spy == []
        arm_a.put(key("arm/joint_target", a), b"ok")
        arm_b.put(key("arm/joint_target", b), b"ok")
        wait_until(lambda: got_a and got_b, 5, "each robot got its own rig's target")
        time.sleep(0.3)
        assert got_a == [key("arm/joint_target", a)] and got_b == [key("arm/joint_target", b)]
        assert spy == [], "rig a's robot never sees rig b's commands"


def test_a_single_rig_user_name_is_not_a_user_of_a_multi_rig_router(two_rigs):
    endpoint, creds = two_rigs
    with pytest.raises(zenoh.ZError):
        raw(endpoint, creds, "robot", password="anything")


def test_our_bus_logs_in_as_its_services_user_on_its_rig(two_rigs):
    endpoint, creds = two_rigs
    a = RIGS[0]
    cfg = BusConfig(mode="client", connect=[endpoint], credentials_dir=str(creds))
    got: list[JointTarget] = []
    with Bus(cfg, rig=a, service="robot") as robot, Bus(cfg, rig=a, service="arm_tracker") as arm:
        robot.subscribe(streams.JOINT_TARGET, got.append)
        pub = arm.publisher(streams.JOINT_TARGET)
        time.sleep(0.5)
        wait_until(lambda: pub.put(JointTarget(joint_rad=[0.0] * 7)) or got, 5, "a target through the ACL")
