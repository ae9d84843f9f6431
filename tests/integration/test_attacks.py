"""The secured router attacked with raw zenoh sessions (zenoh's own client, not our bus): one test
per hole a probe found and per refusal that already held. Loopback only; certificates made here."""

from __future__ import annotations

import contextlib
import json
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from common.security import CA_FILE, client_cert_files, init_credentials, password_file
from common.supervisor import free_loopback_port
from tests.procs import REPO, stop, wait_until

pytestmark = pytest.mark.integration
RIG = "sec"


def raw(endpoint: str, credentials: Path | None, user: str, password: str | None = None, tls: bool = True,
        cert: bool = True) -> zenoh.Session:  # fmt: skip
    """zenoh's own client session: password (and TLS with the CA, and the user's client certificate
    for mutual TLS) as given."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    if credentials is not None:
        pw = password if password is not None else password_file(credentials, user).read_text().strip()
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(pw))
        if tls:
            conf.insert_json5(
                "transport/link/tls/root_ca_certificate", json.dumps(str(credentials / CA_FILE))
            )
        if tls and cert:
            crt, key = client_cert_files(credentials, user)
            conf.insert_json5("transport/link/tls/connect_certificate", json.dumps(str(crt)))
            conf.insert_json5("transport/link/tls/connect_private_key", json.dumps(str(key)))
            conf.insert_json5("transport/link/tls/enable_mtls", "true")
    return zenoh.open(conf)


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    creds = tmp_path_factory.mktemp("attack-creds")
    init_credentials(creds, ["localhost", "127.0.0.1"], days=1)
    port = free_loopback_port()
    endpoint = f"tls/127.0.0.1:{port}"
    log = tmp_path_factory.mktemp("attack-router") / "router.log"
    proc = subprocess.Popen([sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
                             "--credentials", str(creds), "--listen", endpoint, "--rig", RIG],
                            cwd=REPO, stdout=open(log, "wb"), stderr=subprocess.STDOUT)  # noqa: SIM115  # fmt: skip
    deadline = time.monotonic() + 20
    while True:
        try:
            raw(endpoint, creds, "ctl").close()
            break
        except zenoh.ZError:
            if time.monotonic() > deadline or proc.poll() is not None:
                raise AssertionError(log.read_text()) from None
            time.sleep(0.2)
    yield endpoint, creds, log
    stop(proc)


@contextlib.contextmanager
def sessions(endpoint: str, credentials: Path, *users: str) -> Iterator[list[zenoh.Session]]:
    """One raw session per user, all closed after."""
    opened = [raw(endpoint, credentials, u) for u in users]
    try:
        yield opened
    finally:
        for s in opened:
            s.close()


def key(name: str, rig: str = RIG) -> str:
    return f"myolink/{rig}/{name}"


def collect(session: zenoh.Session, key_expr: str) -> tuple[list[str], zenoh.Subscriber]:
    got: list[str] = []
    sub = session.declare_subscriber(key_expr, lambda s: got.append(str(s.key_expr)))
    return got, sub


# -- refusals that held before ----------------------------------------------------------------------
def test_a_wrong_password_plaintext_or_no_credentials_are_refused(secured):
    endpoint, creds, _ = secured
    port = endpoint.rsplit(":", 1)[1]
    for attempt in (lambda: raw(endpoint, creds, "robot", password="guess"),
                    lambda: raw(f"tcp/127.0.0.1:{port}", creds, "robot", tls=False),
                    lambda: raw(endpoint, None, "robot")):  # fmt: skip
        with pytest.raises(zenoh.ZError):
            attempt().close()


def test_a_put_outside_the_roles_streams_never_arrives(secured):
    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "robot", "prosthesis", "hand_tracker") as (robot, intruder, hand):
        got, _sub = collect(robot, key("hand/intent"))
        time.sleep(0.5)
        for _ in range(20):
            intruder.put(key("hand/intent"), b"x")  # the prosthesis does not write intents
        time.sleep(0.5)
        assert got == []
        for _ in range(20):
            hand.put(key("hand/intent"), b"x")  # the hand tracker does
        time.sleep(0.5)
        assert len(got) > 0


def test_7_without_a_client_certificate_the_right_password_is_not_enough(secured):
    endpoint, creds, _ = secured
    with pytest.raises(zenoh.ZError):
        raw(endpoint, creds, "robot", cert=False).close()
    raw(endpoint, creds, "robot").close()  # with its certificate it gets in


# -- holes ------------------------------------------------------------------------------------------
def test_1_no_role_can_declare_another_services_liveliness(secured):
    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "supervisor", "prosthesis") as (watcher, intruder):
        seen: list[str] = []
        watcher.liveliness().declare_subscriber(
            key("alive/**"), lambda s: seen.append(str(s.key_expr)), history=True
        )
        time.sleep(0.3)
        fake = intruder.liveliness().declare_token(key("alive/robot"))  # posing as the robot
        own = intruder.liveliness().declare_token(key("alive/prosthesis"))
        time.sleep(1.0)
        assert key("alive/prosthesis") in seen, "a service's own token still reaches the supervisor"
        assert key("alive/robot") not in seen
        fake.undeclare()
        own.undeclare()


def test_2_rules_name_the_rig_so_no_wildcard_across_rigs_gets_through(secured):
    """(Every rule naming its own rig, so nothing of another rig is allowed at all, is checked on
    the generated rules in test_security_config.py.)"""
    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "robot", "arm_tracker", "robot") as (robot, arm, spy):
        got, _sub = collect(robot, key("arm/joint_target"))
        every_rig, _sub2 = collect(spy, "myolink/*/arm/joint_target")  # listening to all rigs (own session)
        time.sleep(0.5)
        for _ in range(20):
            arm.put("myolink/*/arm/joint_target", b"x")  # every rig at once
        time.sleep(0.5)
        assert got == []
        arm.put(key("arm/joint_target"), b"ok")
        time.sleep(0.5)
        assert got == [key("arm/joint_target")], got
        assert every_rig == [], every_rig


def test_3_the_recorder_may_ask_for_clocks_only(secured):
    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "robot", "recorder", "ctl") as (robot, recorder, operator):
        for verb in ("status", "faults", "clock"):
            robot.declare_queryable(key(f"ctl/robot/{verb}"), lambda q: q.reply(q.key_expr, b"{}"))
        time.sleep(0.5)

        def answers(session: zenoh.Session, verb: str) -> int:
            return sum(1 for r in session.get(key(f"ctl/robot/{verb}"), timeout=1.0) if r.ok is not None)

        assert answers(recorder, "clock") == 1
        assert answers(recorder, "status") == 0 and answers(recorder, "faults") == 0
        assert answers(operator, "faults") == 1  # the experimenter still may


def test_5_a_hosts_bundle_holds_only_its_own_secrets_and_is_enough(secured, tmp_path):
    from common.security import bundle

    endpoint, creds, _ = secured
    host = tmp_path / "robot-host"
    bundle(creds, host, ["robot", "prosthesis"])
    files = sorted(str(f.relative_to(host)) for f in host.rglob("*") if f.is_file())
    assert "ca.key" not in files and "users.txt" not in files and "router.key" not in files
    assert not any(f.startswith("users/arm_tracker") or f.startswith("users/ctl") for f in files), files
    raw(endpoint, host, "robot").close()  # the bundle alone gets the robot in
    router_share = tmp_path / "router-host"
    bundle(creds, router_share, router=True)
    assert sorted(f.name for f in router_share.iterdir()) == [
        "ca.pem",
        "router.key",
        "router.pem",
        "users.txt",
    ]


def test_4_a_role_sees_no_subscriptions_but_those_to_what_it_publishes(secured):
    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "robot", "prosthesis", "arm_tracker") as (robot, intruder, arm):
        robot.declare_subscriber(key("arm/joint_target"), lambda s: None)
        spying = intruder.declare_publisher(key("arm/joint_target"))  # who listens for joint targets?
        owner = arm.declare_publisher(key("arm/joint_target"))
        time.sleep(1.0)
        assert owner.matching_status.matching, "the arm tracker still knows the robot listens"
        assert not spying.matching_status.matching


def test_the_live_view_reads_every_stream_by_name_and_writes_none(secured):
    """The view's role: every stream of its rig, each declared by its table name (as the view
    service does), no put on an actuator's input."""
    from common import streams

    endpoint, creds, _ = secured
    with sessions(endpoint, creds, "view", "robot", "arm_tracker") as (view, robot, arm):
        got: list[str] = []
        subs = [view.declare_subscriber(k, lambda s: got.append(str(s.key_expr)))
                for k in streams.every_key_expr(RIG)]  # fmt: skip
        targets, _sub = collect(robot, key("arm/joint_target"))
        time.sleep(0.5)
        for _ in range(20):
            robot.put(key("robot/state"), b"x")
            arm.put(key("arm/joint_target"), b"x")
            view.put(key("arm/joint_target"), b"x")  # refused: the view drives nothing
        time.sleep(0.5)
        assert key("robot/state") in got and key("arm/joint_target") in got
        assert len(targets) == 20, len(targets)  # the arm tracker's 20, none of the view's
        for sub in subs:
            sub.undeclare()


def test_a_password_with_another_users_certificate_may_do_nothing(secured):
    """The certificate is bound to its user: the robot's password with the prosthesis's client
    certificate (both valid) matches no subject, so the default deny applies to all it does."""
    endpoint, creds, _ = secured
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/auth/usrpwd/user", '"robot"')
    conf.insert_json5(
        "transport/auth/usrpwd/password", json.dumps(password_file(creds, "robot").read_text().strip())
    )
    crt, key_file = client_cert_files(creds, "prosthesis")
    for path, value in (("root_ca_certificate", creds / CA_FILE), ("connect_certificate", crt),
                        ("connect_private_key", key_file)):  # fmt: skip
        conf.insert_json5(f"transport/link/tls/{path}", json.dumps(str(value)))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
    with sessions(endpoint, creds, "recorder") as (recorder,):
        got, _sub = collect(recorder, key("robot/state"))
        time.sleep(0.5)
        try:
            mixed = zenoh.open(conf)
        except zenoh.ZError:
            return  # refused at the door: as good
        for _ in range(20):
            mixed.put(key("robot/state"), b"x")  # the robot's own stream, but not the robot's certificate
        time.sleep(0.5)
        mixed.close()
        assert got == []
        with sessions(endpoint, creds, "robot") as (robot,):
            for _ in range(20):
                robot.put(key("robot/state"), b"x")  # the real robot: name and certificate agree
            time.sleep(0.5)
        assert len(got) == 20


def test_6_with_audit_the_router_logs_each_denial_and_failed_login_once_then_counts(secured, tmp_path):
    """`myolink router --audit`: the first denial of a kind is logged with who, what and where,
    its repeats as a count; failed logins too; allowed traffic not at all."""
    _, creds, _ = secured
    port = free_loopback_port()
    endpoint = f"tls/127.0.0.1:{port}"
    log = tmp_path / "router.log"
    proc = subprocess.Popen([sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
                             "--credentials", str(creds), "--listen", endpoint, "--rig", RIG, "--audit",
                             "--audit-period", "1"],
                            cwd=REPO, stdout=open(log, "wb"), stderr=subprocess.STDOUT)  # noqa: SIM115  # fmt: skip
    try:
        wait_until(lambda: "listening on" in log.read_text(), 20, "audited router up")
        with sessions(endpoint, creds, "prosthesis") as (intruder,):
            for _ in range(20):
                intruder.put(key("hand/intent"), b"x")  # denied: not the prosthesis's stream
                intruder.put(key("prosthesis/state"), b"x")  # allowed
            time.sleep(0.3)
        for _ in range(3):
            with pytest.raises(zenoh.ZError):
                raw(endpoint, creds, "robot", password="guess").close()
        time.sleep(1.5)
    finally:
        stop(proc)
    text = log.read_text()
    denial = f"ACL denied prosthesis Put (ingress) on {key('hand/intent')}"
    assert text.count(denial + "\n") == 1, text  # once in full ...
    repeats = [int(n) for n in re.findall(re.escape(denial) + r": (\d+) more", text)]
    assert sum(repeats) == 19, text  # ... then counted
    assert "failed login: Invalid password" in text
    assert "prosthesis/state" not in text  # allowed traffic leaves no trace
    assert "TRACE" not in text and "DEBUG" not in text
