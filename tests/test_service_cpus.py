"""A service's `cpus` and `nice`: the process really runs where and how it was told, and what
the machine refuses is said aloud."""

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


NICE_PROBE = """
import logging, os, sys
from common.service import set_nice
logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
ok = set_nice(int(sys.argv[1]), logging.getLogger("probe"))
print("ok" if ok else "refused", os.getpriority(os.PRIO_PROCESS, 0))
"""


def test_the_process_runs_at_its_nice_value_or_says_why_not():
    out = subprocess.run(
        [sys.executable, "-c", NICE_PROBE, "-5"], capture_output=True, text=True, check=True
    ).stdout
    if os.geteuid() == 0:
        assert out.splitlines()[-1] == "ok -5"
    else:  # an unprivileged user cannot raise a priority: a warning, and the process runs as before
        assert "nice -5 refused" in out and out.splitlines()[-1].startswith("refused")
