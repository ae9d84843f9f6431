"""Hosts for multi-host tests: network namespaces on one bridge, made and removed by the test.

Addresses come from 198.18.0.0/15 (reserved for network benchmarking), so nothing here can be
confused with a real network; the bridge lives in the router's namespace and each host joins it
with a veth pair. Needs root (CI has it); `skip_reason()` says why a run cannot make them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass, field

SUBNET = "198.18.0"


def skip_reason() -> str | None:
    if os.geteuid() != 0:
        return "network namespaces need root (CI runs this test as root)"
    if shutil.which("ip") is None:
        return "iproute2's `ip` is missing"
    probe = f"myoprobe{os.getpid() % 10000}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True)
    if made.returncode != 0:
        return f"cannot create a network namespace: {made.stderr.decode().strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


@dataclass
class Lab:
    """`hub` holds the bridge (and the router); every other host gets 198.18.0.<n>."""

    hosts: list[str]
    prefix: str = field(default_factory=lambda: f"myo{os.getpid() % 10000}")
    addresses: dict[str, str] = field(default_factory=dict)

    def ns(self, host: str) -> str:
        return f"{self.prefix}{host}"

    def __enter__(self) -> Lab:
        try:
            hub = self.hosts[0]
            for h in self.hosts:
                _ip("netns", "add", self.ns(h))
                _ip("-n", self.ns(h), "link", "set", "lo", "up")
            _ip("-n", self.ns(hub), "link", "add", "br0", "type", "bridge")
            _ip("-n", self.ns(hub), "addr", "add", f"{SUBNET}.1/24", "dev", "br0")
            _ip("-n", self.ns(hub), "link", "set", "br0", "up")
            self.addresses[hub] = f"{SUBNET}.1"
            for i, h in enumerate(self.hosts[1:], start=2):
                a, b = f"port{i}", "eth0"  # made inside their namespaces: short names cannot clash
                _ip(
                    "link",
                    "add",
                    a,
                    "netns",
                    self.ns(hub),
                    "type",
                    "veth",
                    "peer",
                    "name",
                    b,
                    "netns",
                    self.ns(h),
                )
                _ip("-n", self.ns(hub), "link", "set", a, "master", "br0", "up")
                _ip("-n", self.ns(h), "addr", "add", f"{SUBNET}.{i}/24", "dev", b)
                _ip("-n", self.ns(h), "link", "set", b, "up")
                self.addresses[h] = f"{SUBNET}.{i}"
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        for h in self.hosts:  # the veths go with their namespaces
            subprocess.run(["ip", "netns", "del", self.ns(h)], capture_output=True)

    def exec_prefix(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", self.ns(host)]

    def left_over(self) -> list[str]:
        out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        return [line.split()[0] for line in out.splitlines() if line.startswith(self.prefix)]
