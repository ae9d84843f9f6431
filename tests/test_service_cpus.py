"""A service's `cpus`: the process really runs where it was told, and a bad list is refused aloud."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import logging, os, sys
from common.service import set_cpus
logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
ok = set_cpus([int(c) for c in sys.argv[1].split(",")], logging.getLogger("probe"))
print("ok" if ok else "refused", sorted(os.sched_getaffinity(0)))
"""


def probe(cpus: str) -> str:
    """In a child process: pinning the test runner itself would slow the rest of the suite."""
    return subprocess.run(
        [sys.executable, "-c", PROBE, cpus], capture_output=True, text=True, check=True
    ).stdout


def test_the_process_is_pinned_to_its_cpus():
    first = min(os.sched_getaffinity(0))
    out = probe(str(first))
    assert f"ok [{first}]" in out and f"running on CPUs [{first}]" in out


def test_cpus_the_machine_lacks_are_refused_with_a_warning_and_the_process_runs_anywhere():
    out = probe("4095")
    assert "refused" in out and "CPUs [4095] refused" in out
    assert f"{sorted(os.sched_getaffinity(0))}" in out.splitlines()[-1]
