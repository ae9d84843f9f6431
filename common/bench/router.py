"""`myolink bench router`: what the secured router's `--audit` costs in CPU.

A secured router (TLS, mutual TLS, passwords, ACL) on loopback, one client publishing
`prosthesis/state` at a fixed rate and one subscribed to it (the recorder's role), the router's
CPU measured from /proc over each window; with and without `--audit`, alternated, `pairs`
times, so the two are compared on the same machine in the same minutes.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zenoh

from common.rate import RateLoop
from common.security import CA_FILE, client_cert_files, init_credentials, password_file
from common.supervisor import cpu_seconds, free_loopback_port

REPO = Path(__file__).resolve().parent.parent.parent
RIG = "bench"


def _client(endpoint: str, creds: Path, user: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
    conf.insert_json5(
        "transport/auth/usrpwd/password", json.dumps(password_file(creds, user).read_text().strip())
    )
    cert, key = client_cert_files(creds, user)
    for path, value in (("root_ca_certificate", creds / CA_FILE), ("connect_certificate", cert),
                        ("connect_private_key", key)):  # fmt: skip
        conf.insert_json5(f"transport/link/tls/{path}", json.dumps(str(value)))
    conf.insert_json5("transport/link/tls/enable_mtls", "true")
    return zenoh.open(conf)


def _window(creds: Path, audit: bool, rate_hz: float, seconds: float) -> dict:
    endpoint = f"tls/127.0.0.1:{free_loopback_port()}"
    argv = [sys.executable, "-m", "common.cli", "router", "--config", str(REPO / "deploy/zenoh/router.json5"),
            "--credentials", str(creds), "--listen", endpoint, "--rig", RIG] + (["--audit"] if audit else [])  # fmt: skip
    router = subprocess.Popen(argv, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                pub = _client(endpoint, creds, "prosthesis")
                break
            except zenoh.ZError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        sub = _client(endpoint, creds, "recorder")
        key = f"myolink/{RIG}/prosthesis/state"
        received = []
        sub.declare_subscriber(key, lambda _s: received.append(1))
        time.sleep(0.5)
        loop, payload, sent = RateLoop(rate_hz), b"x" * 200, 0
        cpu0, t0 = cpu_seconds(router.pid), time.monotonic()
        while time.monotonic() - t0 < seconds:
            pub.put(key, payload)
            sent += 1
            loop.sleep()
        cpu1, wall = cpu_seconds(router.pid), time.monotonic() - t0
        time.sleep(0.2)
        pub.close()
        sub.close()
    finally:
        router.terminate()
        router.wait(10)
    return {"audit": audit, "sent_per_s": round(sent / wall), "received": len(received), "sent": sent,
            "router_cpu_pct": round(100.0 * (cpu1 - cpu0) / wall, 1)}  # fmt: skip


def run_router_bench(rate_hz: float = 1600.0, seconds: float = 10.0, pairs: int = 2) -> dict:
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        creds = Path(tmp)
        init_credentials(creds, ["localhost", "127.0.0.1"], users=["prosthesis", "recorder"], days=1)
        windows = [_window(creds, audit, rate_hz, seconds) for _ in range(pairs) for audit in (False, True)]
    plain = [w["router_cpu_pct"] for w in windows if not w["audit"]]
    audited = [w["router_cpu_pct"] for w in windows if w["audit"]]
    return {"rate_hz": rate_hz, "seconds": seconds, "windows": windows,
            "router_cpu_pct_median": {"plain": float(np.median(plain)), "audit": float(np.median(audited))},
            "ratio_audit_vs_plain": round(float(np.median(audited) / max(np.median(plain), 1e-9)), 2)}  # fmt: skip
