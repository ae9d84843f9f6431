"""compose.yaml run for real: the image built from Debian packages and the project's wheels, the
router and one container per service through podman, the main job to its end, the recording read
from the `runs` volume, and nothing left behind. `make deploy-test` (a few minutes: not in the
default suite); docs/deployment.md, "Containers"."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.procs import REPO, wait_until

pytestmark = [pytest.mark.containers, pytest.mark.slow]
PROJECT = "myolinke2e"
SERVICES = ("router", "recorder", "robot", "prosthesis", "arm_tracker", "hand_tracker", "acquisition")
SCENARIO_S = 66.0  # reach_grasp_lift, once (acquisition.loop=false below)
TOOLS = ("podman", "runc", "debootstrap", "docker-compose")


def skip_reason() -> str | None:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        return f"missing {', '.join(missing)} (apt install podman runc debootstrap docker-compose)"
    if os.geteuid() != 0:
        return "needs root (podman's system storage, debootstrap)"
    return None


pytestmark.append(pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or ""))


def _run(argv: list[str], env: dict, timeout: float, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run(argv, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)
    if check:
        assert done.returncode == 0, (argv, done.stdout[-2000:], done.stderr[-3000:])
    return done


def _state(env: dict, name: str) -> dict:
    out = _run(["podman", "inspect", f"{PROJECT}_{name}_1", "--format", "{{json .State}}"], env, 30)
    return json.loads(out.stdout)


def _left_over(env: dict) -> dict[str, list[str]]:
    found = {}
    for kind, argv in (("containers", ["podman", "ps", "-a", "--format", "{{.Names}}"]),
                       ("volumes", ["podman", "volume", "ls", "--format", "{{.Name}}"]),
                       ("networks", ["podman", "network", "ls", "--format", "{{.Name}}"])):  # fmt: skip
        names = _run(argv, env, 30).stdout.split()
        found[kind] = [n for n in names if n.startswith(PROJECT)]
    return found


def test_compose_runs_the_main_job_in_containers_and_leaves_nothing_behind(tmp_path):
    env = {**os.environ, "CONTAINERS_CONF": str(REPO / "build" / "containers.conf"), "PYTHON": sys.executable}
    t0 = time.monotonic()
    _run(["deploy/container/build-image.sh"], env, 900)
    build_s = time.monotonic() - t0

    socket = tmp_path / "podman.sock"
    env["DOCKER_HOST"] = f"unix://{socket}"
    api = subprocess.Popen(["podman", "system", "service", "--time=0", f"unix://{socket}"], env=env,
                           stdout=subprocess.DEVNULL, stderr=open(tmp_path / "podman.log", "wb"))  # fmt: skip # noqa: SIM115
    health = subprocess.Popen(["deploy/container/healthchecks.sh"], cwd=REPO, env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)  # fmt: skip
    override = tmp_path / "once.yaml"  # the operator's scenario once, not looped, so the run has an end
    override.write_text('services:\n  acquisition:\n    command: ["run", "acquisition", "-c", '
                        '"deploy/hosts/compose.toml", "--set", "acquisition.synthetic.loop=false"]\n')  # fmt: skip
    compose = ["docker-compose", "-p", PROJECT, "-f", str(REPO / "compose.yaml"), "-f", str(override)]
    try:
        wait_until(socket.exists, 20, "podman's Docker API")
        t0 = time.monotonic()
        _run([*compose, "up", "-d"], env, 600)
        up_s = time.monotonic() - t0
        time.sleep(SCENARIO_S + 6.0)
        states = {name: _state(env, name) for name in SERVICES}
        unhealthy = {
            n: s["Health"]["Status"] for n, s in states.items() if s["Health"]["Status"] != "healthy"
        }
        assert not unhealthy, unhealthy
        t0 = time.monotonic()
        _run([*compose, "stop"], env, 120)
        stop_s = time.monotonic() - t0
        exits = {name: _state(env, name)["ExitCode"] for name in SERVICES}
        assert set(exits.values()) == {0}, exits  # every one on SIGTERM, none SIGKILLed after the grace
        restarts = {name: int(_run(["podman", "inspect", f"{PROJECT}_{name}_1", "--format", "{{.RestartCount}}"],
                                   env, 30).stdout) for name in SERVICES}  # fmt: skip
        assert set(restarts.values()) == {0}, restarts
        volume = Path(_run(["podman", "volume", "inspect", f"{PROJECT}_runs", "--format", "{{.Mountpoint}}"],
                           env, 30).stdout.strip())  # fmt: skip
        recordings = sorted(volume.glob("recording-*.mcap"))
        assert len(recordings) == 1, recordings
        report = json.loads(_run([sys.executable, "-m", "common.cli", "report", str(recordings[0]), "--json"],
                                 env, 120).stdout)  # fmt: skip
    finally:
        _run([*compose, "down", "-v"], env, 180, check=False)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(health.pid, 15)
        api.terminate()
        api.wait(20)
    assert _left_over(env) == {"containers": [], "volumes": [], "networks": []}
    outcome = report["outcome"]
    assert outcome["grasped"] and outcome["lifted_m"] >= 0.05 and outcome["held_s"] >= 15.0, outcome
    assert not outcome["dropped"] and outcome["released_on_pedestal"], outcome
    assert report["latency"]["end_to_end_ms"]["n"] > 100

    # the same job on this host, no containers, in the same session (`make run`'s command)
    base = subprocess.run([sys.executable, "-m", "common.cli", "up", "--duration", str(SCENARIO_S), "--json",
                           "--no-progress", "--set", f'up.run_dir="{tmp_path / "host"}"'],
                          cwd=REPO, capture_output=True, text=True, timeout=300)  # fmt: skip
    host = json.loads(base.stdout)
    figures = {
        "image build s": round(build_s, 1), "compose up s": round(up_s, 1), "compose stop s": round(stop_s, 1),
        "containers": {"outcome": outcome, "sEMG → finger p50 ms": report["latency"]["end_to_end_ms"]["p50"],
                       "IMU → joint p50 ms": report["latency"]["motion_to_joint_ms"]["p50"]},
        "host (myolink up)": {"outcome": host["outcome"], "sEMG → finger p50 ms": host["latency"]["end_to_end_ms"]["p50"],
                              "IMU → joint p50 ms": host["latency"]["motion_to_joint_ms"]["p50"]},
    }  # fmt: skip
    print("\ncompose in containers vs the host:", json.dumps(figures, indent=1))
    (tmp_path / "deploy-test.json").write_text(json.dumps(figures, indent=1))
