"""The full task across hosts: router, sensing, estimation and robot in their own network
namespaces, TLS + authentication + ACL on, compared with the same deployment on loopback."""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from common.netem import nft_loss_rules
from common.security import init_credentials
from common.supervisor import free_loopback_port
from tests.netns import Lab, skip_reason
from tests.procs import REPO, read_events, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]
HOSTS = {"sensing": 62, "estimation": 72, "robot": 78, "prosthesis": 78}  # seconds each host's `up` runs
# the loopback comparison needs latencies, not the whole task: its hosts run for the task's first 30 s
LATENCY_ONLY = {"sensing": 30, "estimation": 40, "robot": 46, "prosthesis": 46}
START_ORDER = ("robot", "prosthesis", "estimation", "sensing")  # consumers first; acquisition waits for them


def _wait_listening(prefix: list[str], port: int, timeout_s: float = 20) -> None:
    def listening() -> bool:
        out = subprocess.run(
            [*prefix, "ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True
        ).stdout
        return bool(out.strip())

    wait_until(listening, timeout_s, f"router listening on {port}")


def signal_group(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def deploy(tmp: Path, credentials: Path, models: Path, router_ip: str, port: int,
           prefix_of=lambda host: [], port_of=None, restart_router_after_s: float = 0.0,
           durations: dict[str, int] = HOSTS) -> dict[str, dict]:  # fmt: skip
    """Run the router and one `myolink up` per host (for `durations[host]` s); return each host's JSON summary.
    `port_of(host)` may send a host through another port (a delay proxy) instead of the router's;
    `restart_router_after_s` (from the last host's start) kills the router and starts it again."""
    endpoint = f"tls/{router_ip}:{port}"
    argv = [*prefix_of("router"), sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
            "--credentials", str(credentials), "--listen", endpoint, "--rig", "lab"]  # fmt: skip
    log = open(tmp / "router.log", "ab")  # noqa: SIM115
    # each in its own session, signalled as a group: `unshare --fork` (a host's own clock) does
    # not pass signals on to the process it runs
    routers = [subprocess.Popen(argv, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)]

    def restart_router() -> None:
        signal_group(routers[-1], signal.SIGKILL)
        routers[-1].wait(10)
        time.sleep(1.0)  # down for a second, then back on the same endpoint
        routers.append(
            subprocess.Popen(argv, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        )

    procs: dict[str, subprocess.Popen] = {}
    timer = threading.Timer(restart_router_after_s, restart_router) if restart_router_after_s else None
    try:
        _wait_listening(prefix_of("router"), port)
        for host in START_ORDER:
            events = tmp / f"{host}.events.jsonl"
            procs[host] = subprocess.Popen(
                [*prefix_of(host), sys.executable, "-m", "common.cli", "up", "-c", f"deploy/hosts/{host}.toml",
                 "--duration", str(durations[host]), "--json", "--no-progress", "--no-floor", "--events", str(events),
                 "--rig", "lab", "--set", f'bus.connect=["tls/{router_ip}:{(port_of or (lambda h: port))(host)}"]',
                 "--set", f'bus.credentials_dir="{credentials}"', "--set", f'up.run_dir="{tmp / host}"',
                 "--set", f'hand_tracker.gesture_model="{models / "gesture.json"}"',
                 "--set", f'hand_tracker.force_model="{models / "force.json"}"'],
                cwd=REPO, stdout=subprocess.PIPE, stderr=open(tmp / f"{host}.err", "wb"), text=True,  # noqa: SIM115
                start_new_session=True,
            )  # fmt: skip
            wait_until(lambda events=events, proc=procs[host]: proc.poll() is not None or
                       any(e["event"] == "alive" for e in read_events(events)), 60, f"{host} services up")  # fmt: skip
            time.sleep(2.0)  # let every host's services be up before the next starts
        if timer:
            timer.start()
        out = {}
        for host, proc in procs.items():
            stdout, _ = proc.communicate(timeout=durations[host] + 60)
            assert proc.returncode == 0, (host, (tmp / f"{host}.err").read_text()[-3000:])
            out[host] = json.loads(stdout)
        return out
    finally:
        if timer:
            timer.cancel()
            timer.join()
        for proc in procs.values():
            if proc.poll() is None:
                signal_group(proc, signal.SIGKILL)
        signal_group(routers[-1], signal.SIGTERM)
        routers[-1].wait(10)


# each host's CLOCK_MONOTONIC apart from the others' (the router shares the trackers' clock)
CLOCK_OFFSETS_S = {"sensing": 3600, "robot": -120, "estimation": 777, "router": 777, "prosthesis": 45}


SERVICES_OF = {
    "sensing": ("recorder", "acquisition"),
    "estimation": ("arm_tracker", "hand_tracker"),
    "robot": ("robot",),
    "prosthesis": ("prosthesis",),
}  # as in deploy/hosts/*.toml


def true_offset_s(host: str) -> int:
    """The host's monotonic clock minus this machine's: CLOCK_OFFSETS_S[host], a negative one capped
    so that the clock stays well above zero on a freshly booted machine."""
    offset = CLOCK_OFFSETS_S[host]
    if offset < 0:
        offset = -min(-offset, int(time.clock_gettime(time.CLOCK_MONOTONIC)) - 60)
    return offset


def own_clock(host: str) -> list[str]:
    """A time namespace: the host's CLOCK_MONOTONIC `true_offset_s(host)` from this machine's."""
    return ["unshare", "--time", "--monotonic", str(true_offset_s(host)), "--fork"]


def offset_errors_us(recording: Path) -> dict[str, dict[str, float]]:
    """Per service, the recorder's offset estimate furthest from the true offset of the time
    namespaces (known exactly here, as no real deployment knows it), with the bound it claimed then."""
    from common import streams
    from common.mcap_io import McapReader

    host_of = {svc: host for host, names in SERVICES_OF.items() for svc in names}
    worst: dict[str, dict[str, float]] = {}
    for m in McapReader(recording).messages():
        if not m.key.endswith("/" + streams.CLOCK_OFFSETS.name):
            continue
        offsets = m.decode()
        reference = true_offset_s(host_of[offsets.reference])
        for svc, off in offsets.offset_ns.items():
            error_us = (off - (true_offset_s(host_of[svc]) - reference) * 1e9) / 1e3
            bound_us = offsets.uncertainty_ns.get(svc, 0) / 1e3
            if (
                svc not in worst
                or abs(error_us) - bound_us > abs(worst[svc]["error_us"]) - worst[svc]["bound_us"]
            ):
                worst[svc] = {"error_us": round(error_us, 1), "bound_us": round(bound_us, 1)}
    assert worst, "the recorder recorded no clock offsets"
    return worst


def _check_task(result: dict[str, dict]) -> dict:
    outcome = result["robot"]["outcome"]
    # held: of ~20 s lifted (lift 8 s + hold 12 s), in wall time
    assert outcome["grasped"] and outcome["lifted_m"] >= 0.05 and outcome["held_s"] >= 15.0, outcome
    assert not outcome["dropped"], outcome
    assert result["sensing"]["tracking"]["joint_rmse_deg"]["mean"] < 5.0, result["sensing"]["tracking"]
    return _latencies(result)


def _latencies(result: dict[str, dict]) -> dict:
    """The recorder's host reports latency (and tracking) from its recording; no service restarted."""
    report = result["sensing"]
    assert report["latency"]["end_to_end_ms"]["n"] > 100
    for host, summary in result.items():
        for name, svc in summary["services"].items():
            assert svc["restarts"] == 0, (host, name)
    assert report["prosthesis"]["force_tracking"], report.get("prosthesis")
    return {**report["latency"], "prosthesis": report["prosthesis"]}


def result_prosthesis_tracked(latency: dict) -> bool:
    tracking = latency["prosthesis"]["force_tracking"]
    return all(m["samples"] > 100 and m["rmse_n"] < 1.0 for m in tracking.values())


@pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")
def test_task_completes_across_namespace_hosts_and_matches_loopback(tmp_path, trained_models):
    """Five hosts, each in its network namespace and with its own monotonic clock, against the
    same deployment on loopback (one clock, no namespaces; its latencies over the task's first 30 s)."""
    credentials = tmp_path / "credentials"
    init_credentials(credentials, ["localhost", "127.0.0.1", "198.18.0.1"], days=1)
    models = trained_models
    (tmp_path / "clocks").mkdir()
    with Lab(["router", *HOSTS]) as lab:
        # every host with its own CLOCK_MONOTONIC (Linux time namespaces), as real machines have
        clocks = deploy(tmp_path / "clocks", credentials, models, lab.addresses["router"], 7447,
                        prefix_of=lambda host: [*lab.exec_prefix(host), *own_clock(host)])  # fmt: skip
    assert not lab.left_over(), "namespaces left behind"
    ns_latency = _check_task(clocks)
    outcome = clocks["robot"]["outcome"]
    assert outcome["released_on_pedestal"] and outcome["pinch_held_s"] >= 3.0, outcome
    skipped = {h: sum(svc["counters"].get("clock.unchecked", 0) for svc in r["services"].values())
               for h, r in clocks.items()}  # fmt: skip
    established = {f"{h}/{name}": {k.split(".")[1]: v for k, v in svc["gauges"].items() if k.endswith(".established_ms")}
                   for h, r in clocks.items() for name, svc in r["services"].items()}  # fmt: skip
    future = sum(
        svc["counters"].get("rejected.future", 0) for r in clocks.values() for svc in r["services"].values()
    )
    assert future == 0
    # each estimated offset within the bound it claims of the namespaces' true offset (the
    # estimate's rounding, 1 µs, allowed for)
    offsets = offset_errors_us(tmp_path / "clocks" / "sensing" / "recording.mcap")
    assert set(offsets) >= {"acquisition", "arm_tracker", "hand_tracker", "robot", "prosthesis"}, offsets
    assert all(abs(e["error_us"]) <= e["bound_us"] + 1.0 for e in offsets.values()), offsets
    # the same deployment on one clock: every host on this machine's loopback
    (tmp_path / "lo").mkdir()
    lo_latency = _latencies(
        deploy(
            tmp_path / "lo", credentials, models, "127.0.0.1", free_loopback_port(), durations=LATENCY_ONLY
        )
    )
    own, one = ns_latency["end_to_end_ms"]["p50"], lo_latency["end_to_end_ms"]["p50"]
    print("\nhosts with their own clocks:", json.dumps({"offsets_s": CLOCK_OFFSETS_S, "sEMG → finger p50 own clocks": own,
          "one clock (loopback)": one, "comparisons skipped before an offset": skipped, "rejected as future": future,
          "offset established after (ms)": established, "offset error vs truth (µs)": offsets,
          "clock": ns_latency.get("clock")}, indent=1))  # fmt: skip
    # a gross check only (an offset wrong by a host's clock would be off by minutes): the two runs'
    # latencies differ by load and by the namespaces' veth links, not by their clocks
    assert abs(own - one) < 20.0, (own, one)
    figures = {}
    for name, key in (("sEMG → finger", "end_to_end_ms"), ("IMU → joint", "motion_to_joint_ms"),
                      ("sEMG → prosthesis", "sEMG_to_prosthesis_ms")):  # fmt: skip
        ns, lo = ns_latency.get(key, {}), lo_latency.get(key, {})
        if ns.get("n") and lo.get("n"):
            figures[name] = {
                "namespaces_p50": ns["p50"],
                "loopback_p50": lo["p50"],
                "ratio": ns["p50"] / lo["p50"],
            }
    print("\nmulti-host vs loopback (p50 ms):", json.dumps(figures, indent=2))
    (tmp_path / "multihost.json").write_text(json.dumps({"namespaces": ns_latency, "loopback": lo_latency,
                                                          "figures": figures}, indent=2))  # fmt: skip
    assert {"sEMG → finger", "IMU → joint", "sEMG → prosthesis"} <= set(figures)
    assert result_prosthesis_tracked(ns_latency)


@pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or "")
def test_task_completes_over_slow_and_lossy_links_and_a_router_restart(tmp_path, trained_models):
    """Transport faults between hosts: the robot host reaches the router through a userspace proxy
    adding 20 ± 5 ms each way (no tc netem here), nftables drops 3 % of the estimation host's
    packets to the router (TCP retransmits them), and the router is killed and restarted during the
    grasp. The clients reconnect and the task completes; the robot's actuation latency shows the
    link's delay."""
    credentials = tmp_path / "credentials"
    init_credentials(credentials, ["198.18.0.1"], days=1)
    models = trained_models
    with Lab(["router", *HOSTS]) as lab:
        router_ip = lab.addresses["router"]
        proxy = subprocess.Popen(
            [*lab.exec_prefix("router"), sys.executable, "-m", "common.cli", "netem", "proxy", "--listen",
             f"{router_ip}:7448", "--to", f"{router_ip}:7447", "--delay-ms", "20", "--jitter-ms", "5"],
            cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
        )  # fmt: skip
        try:
            for cmd in nft_loss_rules("myolink_loss", router_ip, 3):
                subprocess.run([*lab.exec_prefix("estimation"), *cmd], check=True, capture_output=True)
            result = deploy(tmp_path, credentials, models, router_ip, 7447, prefix_of=lab.exec_prefix,
                            port_of=lambda host: 7448 if host == "robot" else 7447,
                            restart_router_after_s=22.0)  # fmt: skip
            dropped = subprocess.run([*lab.exec_prefix("estimation"), "nft", "list", "table", "inet", "myolink_loss"],
                                     capture_output=True, text=True).stdout  # fmt: skip
        finally:
            proxy.terminate()
            proxy.wait(10)
    assert (tmp_path / "router.log").read_text().count("listening on") == 2, "the router was restarted"
    latency = _check_task(result)
    print(
        "\nslow + lossy links:", json.dumps({k: latency[k] for k in ("end_to_end_ms", "motion_to_joint_ms")})
    )
    lost = re.search(r"counter packets (\d+)", dropped)
    assert lost and int(lost.group(1)) > 0, dropped  # nftables really dropped packets
    assert latency["end_to_end_ms"]["p50"] > 20.0  # the intent crossed the 20 ms link to the robot
