"""compose.yaml passes Debian's docker-compose validator (offline, no engine) and covers the system."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
COMPOSE = shutil.which("docker-compose")
pytestmark = pytest.mark.skipif(
    COMPOSE is None, reason="docker-compose missing (apt-get install docker-compose; CI does)"
)


def config(path: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([COMPOSE, "-f", str(path), "config", *extra], capture_output=True, text=True,
                          cwd=path.parent, timeout=60)  # fmt: skip


def test_compose_file_is_valid_and_runs_every_service_behind_the_router():
    done = config(REPO / "compose.yaml", "--services")
    assert done.returncode == 0, done.stderr
    services = set(done.stdout.split())
    expected = {"router", "credentials", "models", "recorder", "robot", "prosthesis", "arm_tracker", "hand_tracker",
                "acquisition"}  # fmt: skip
    assert services == expected
    full = config(REPO / "compose.yaml").stdout
    assert full.count("healthcheck:") == len(expected) - 2  # all but the two one-shot jobs
    assert "image: myolink:latest" in full and (REPO / "deploy/Dockerfile").exists()


def test_each_container_mounts_only_its_own_secrets_and_the_network_is_in_the_test_range():
    import ipaddress

    import yaml

    spec = yaml.safe_load(config(REPO / "compose.yaml").stdout)
    for name, svc in spec["services"].items():
        volumes = {v["source"] if isinstance(v, dict) else v.split(":")[0] for v in svc.get("volumes", [])}
        secrets = {v for v in volumes if v == "ca" or v.startswith("cred_")}
        if name == "credentials":
            assert "ca" in secrets  # the only one that sees the CA's key
        elif name == "models":
            assert not secrets  # trains offline, never joins the network
        else:
            assert secrets == {f"cred_{name}"}, (name, secrets)
    for net in spec["networks"].values():
        for pool in net["ipam"]["config"]:
            assert ipaddress.ip_network(pool["subnet"]).subnet_of(ipaddress.ip_network("198.18.0.0/15"))
    assert all(p.startswith("127.0.0.1:") for p in spec["services"]["router"]["ports"])


def test_the_validator_rejects_an_unknown_key(tmp_path):
    broken = tmp_path / "compose.yaml"
    broken.write_text(
        (REPO / "compose.yaml").read_text().replace("restart: on-failure", "restartt: on-failure", 1)
    )
    assert config(broken, "-q").returncode != 0
