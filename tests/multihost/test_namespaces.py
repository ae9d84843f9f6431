"""The full task across hosts: router, sensing, estimation and robot in their own network
namespaces, TLS + authentication + ACL on, compared with the same deployment on loopback."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from common.security import init_credentials
from common.supervisor import free_loopback_port
from tests.netns import Lab, skip_reason
from tests.procs import REPO, read_events, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]
HOSTS = {"sensing": 62, "estimation": 72, "robot": 78, "prosthesis": 78}  # seconds each host's `up` runs
START_ORDER = ("robot", "prosthesis", "estimation", "sensing")  # consumers first; acquisition waits for them


def _models(tmp: Path) -> Path:
    models = tmp / "models"
    for kind in ("gesture", "force"):
        subprocess.run([sys.executable, "-m", "common.cli", "train", kind, "--out", str(models / f"{kind}.json")],
                       cwd=REPO, check=True, capture_output=True, timeout=120)  # fmt: skip
    return models


def _wait_listening(prefix: list[str], port: int, timeout_s: float = 20) -> None:
    def listening() -> bool:
        out = subprocess.run(
            [*prefix, "ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True
        ).stdout
        return bool(out.strip())

    wait_until(listening, timeout_s, f"router listening on {port}")


def deploy(tmp: Path, credentials: Path, models: Path, router_ip: str, port: int,
           prefix_of=lambda host: []) -> dict[str, dict]:  # fmt: skip
    """Run the router and one `myolink up` per host; return each host's JSON summary."""
    endpoint = f"tls/{router_ip}:{port}"
    router = subprocess.Popen(
        [*prefix_of("router"), sys.executable, "-m", "common.cli", "router", "--config", "deploy/zenoh/router.json5",
         "--credentials", str(credentials), "--listen", endpoint],
        cwd=REPO, stdout=open(tmp / "router.log", "wb"), stderr=subprocess.STDOUT,  # noqa: SIM115
    )  # fmt: skip
    procs: dict[str, subprocess.Popen] = {}
    try:
        _wait_listening(prefix_of("router"), port)
        for host in START_ORDER:
            events = tmp / f"{host}.events.jsonl"
            procs[host] = subprocess.Popen(
                [*prefix_of(host), sys.executable, "-m", "common.cli", "up", "-c", f"deploy/hosts/{host}.toml",
                 "--duration", str(HOSTS[host]), "--json", "--no-progress", "--events", str(events),
                 "--rig", "lab", "--set", f'bus.connect=["{endpoint}"]',
                 "--set", f'bus.credentials_dir="{credentials}"', "--set", f'up.run_dir="{tmp / host}"',
                 "--set", f'hand_tracker.gesture_model="{models / "gesture.json"}"',
                 "--set", f'hand_tracker.force_model="{models / "force.json"}"'],
                cwd=REPO, stdout=subprocess.PIPE, stderr=open(tmp / f"{host}.err", "wb"), text=True,  # noqa: SIM115
            )  # fmt: skip
            wait_until(lambda events=events, proc=procs[host]: proc.poll() is not None or
                       any(e["event"] == "alive" for e in read_events(events)), 60, f"{host} services up")  # fmt: skip
            time.sleep(2.0)  # let every host's services be up before the next starts
        out = {}
        for host, proc in procs.items():
            stdout, _ = proc.communicate(timeout=HOSTS[host] + 60)
            assert proc.returncode == 0, (host, (tmp / f"{host}.err").read_text()[-3000:])
            out[host] = json.loads(stdout)
        return out
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        router.terminate()
        router.wait(10)


def _check_task(result: dict[str, dict]) -> dict:
    outcome = result["robot"]["outcome"]
    assert outcome["grasped"] and outcome["lifted_m"] >= 0.05 and outcome["held_s"] >= 10.0, outcome
    assert not outcome["dropped"], outcome
    report = result["sensing"]  # the recorder's host reports tracking and latency from its recording
    assert report["tracking"]["joint_rmse_deg"]["mean"] < 5.0, report["tracking"]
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
def test_task_completes_across_namespace_hosts_and_matches_loopback(tmp_path):
    credentials = tmp_path / "credentials"
    init_credentials(credentials, ["localhost", "127.0.0.1", "198.18.0.1"], days=1)
    models = _models(tmp_path)
    (tmp_path / "ns").mkdir()
    with Lab(["router", *HOSTS]) as lab:
        ns_latency = _check_task(deploy(tmp_path / "ns", credentials, models, lab.addresses["router"], 7447,
                                        prefix_of=lab.exec_prefix))  # fmt: skip
    assert not lab.left_over(), "namespaces left behind"
    (tmp_path / "lo").mkdir()
    lo_latency = _check_task(deploy(tmp_path / "lo", credentials, models, "127.0.0.1", free_loopback_port()))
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
