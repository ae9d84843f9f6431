"""How a service is scheduled (common/sched.py): the process really runs where and how it was
told, and what the machine refuses is said aloud."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import logging, os, sys, threading
from common.sched import set_cpus
logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
go, seen = threading.Event(), []
t = threading.Thread(target=lambda: (go.wait(), seen.append(sorted(os.sched_getaffinity(0)))))
t.start()  # like zenoh's threads: running before the service pins itself
ok = set_cpus([int(c) for c in sys.argv[1].split(",")], logging.getLogger("probe"))
go.set()
t.join()
assert seen[0] == sorted(os.sched_getaffinity(0)), f"a running thread kept {seen[0]}"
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
import logging, os, sys, threading
from common.sched import set_nice
logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
go, seen = threading.Event(), []
t = threading.Thread(target=lambda: (go.wait(), seen.append(os.getpriority(os.PRIO_PROCESS, 0))))
t.start()
ok = set_nice(int(sys.argv[1]), logging.getLogger("probe"))
go.set()
t.join()
assert seen[0] == os.getpriority(os.PRIO_PROCESS, 0), f"a running thread kept nice {seen[0]}"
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


SLICE_PROBE = """
import logging, sys, threading
from common.sched import set_slice, set_timer_slack, thread_slice_ns
logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(message)s")
log = logging.getLogger("probe")
go, earlier = threading.Event(), []
t = threading.Thread(target=lambda: (go.wait(), earlier.append(thread_slice_ns())))
t.start()  # like zenoh's threads: running before the service asks
before = thread_slice_ns()
ok = set_slice(float(sys.argv[1]), log)
slack = set_timer_slack(1.0, log)
go.set()
t.join()
print("ok" if ok else "refused", before, thread_slice_ns(), earlier[0], slack)
"""


def test_every_thread_gets_the_scheduler_slice_those_already_running_too():
    out = subprocess.run(
        [sys.executable, "-c", SLICE_PROBE, "30"], capture_output=True, text=True, check=True
    ).stdout
    verdict, before, after, earlier, slack = out.splitlines()[-1].split()
    if verdict == "refused":  # an older kernel or a sandbox: said aloud, the thread runs as before
        assert "scheduler slice 100 µs" in out and after == before
        return
    assert "threads ask for a 100 µs scheduler slice" in out  # 30 µs is below the kernel's floor
    assert int(after) == 100_000 and earlier == after != before
    assert slack == "True"
