"""The supervisor's CPU accounting (`up --json`: services.<name>.cpu_pct, cpu.total_pct)."""

from __future__ import annotations

import subprocess
import sys
import time

from common.clock import now_ns
from common.supervisor import CpuAccount, cpu_seconds


def _account(code: str, seconds: float = 1.6) -> CpuAccount:
    proc = subprocess.Popen([sys.executable, "-c", code])
    account = CpuAccount()
    account.started(now_ns())
    try:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            account.sample(proc.pid, now_ns())
            time.sleep(0.05)
        account.sample(proc.pid, now_ns(), force=True)
    finally:
        proc.kill()
        proc.wait()
    return account


def test_a_busy_process_reads_near_one_core_and_a_sleeping_one_near_none():
    busy = _account("while True: pass")
    idle = _account("import time; time.sleep(30)")
    # a noisy 2-core machine may take a share from the busy one; far from an idle one all the same
    assert busy.pct() is not None and busy.pct() > 40.0, busy
    assert idle.pct() is not None and idle.pct() < 15.0, idle


def test_restarts_add_up_and_a_gone_process_reads_none():
    account = CpuAccount(done_s=2.0, current_s=0.5)
    account.started(now_ns())  # a new process of the same service
    assert account.total_s == 2.5 and account.pct() is None  # no samples of the new one yet
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    assert cpu_seconds(proc.pid) is None


def test_resident_memory_is_read_and_grows_with_what_the_process_holds():
    from common.supervisor import rss_mb

    code = "import sys, time; b = bytearray(200 * 2**20); b[::4096] = b'x' * len(b[::4096]); print(1, flush=True); time.sleep(30)"
    small = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    big = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
    try:
        big.stdout.readline()  # its 200 MiB are touched
        time.sleep(0.2)
        assert rss_mb(big.pid) - rss_mb(small.pid) > 150
    finally:
        for p in (small, big):
            p.kill()
            p.wait()
    assert rss_mb(big.pid) is None
