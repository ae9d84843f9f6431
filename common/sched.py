"""How the OS schedules a service: its CPUs, nice value, realtime priority, and wake-up latency
hints (a short EEVDF slice for its threads, a fine timer slack for its loop).

Each call reports what it did or why it was refused and returns whether it took effect: a
setting this kernel or user cannot have never stops a service, it runs as usual and says so.
"""

from __future__ import annotations

import ctypes
import logging
import os
import platform
import threading

PR_SET_TIMERSLACK = 29
SCHED_SETATTR_NR = {"x86_64": 314, "aarch64": 274}  # sched_setattr(2); Python has no wrapper
SLICE_MIN_US, SLICE_MAX_US = 100, 100_000  # the kernel clamps a fair task's slice to this


class _SchedAttr(ctypes.Structure):
    """struct sched_attr (SCHED_ATTR_SIZE_VER1), see sched_setattr(2)."""

    _fields_ = [
        ("size", ctypes.c_uint32),
        ("sched_policy", ctypes.c_uint32),
        ("sched_flags", ctypes.c_uint64),
        ("sched_nice", ctypes.c_int32),
        ("sched_priority", ctypes.c_uint32),
        ("sched_runtime", ctypes.c_uint64),
        ("sched_deadline", ctypes.c_uint64),
        ("sched_period", ctypes.c_uint64),
        ("sched_util_min", ctypes.c_uint32),
        ("sched_util_max", ctypes.c_uint32),
    ]


def set_realtime(priority: int, log: logging.Logger) -> bool:
    """SCHED_FIFO for the calling thread (the loop), so a loaded machine wakes it on time."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError, AttributeError) as e:
        log.warning("realtime priority %d refused (%s): running at normal priority", priority, e)
        return False
    log.info("loop runs under SCHED_FIFO priority %d", priority)
    return True


def _threads() -> list[int]:
    """Every thread of this process now (zenoh's runtime threads included): Linux keeps CPUs
    and nice values per thread, and a new thread inherits its creator's."""
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


def set_cpus(cpus: list[int], log: logging.Logger) -> bool:
    """Pin the whole process (its zenoh threads too) to these CPUs."""
    try:
        for tid in _threads():
            os.sched_setaffinity(tid, cpus)
    except (OSError, ValueError) as e:
        log.warning("CPUs %s refused (%s): running on any", cpus, e)
        return False
    log.info("running on CPUs %s", cpus)
    return True


def set_nice(nice: int, log: logging.Logger) -> bool:
    """The whole process's nice value (its zenoh threads too)."""
    try:
        for tid in _threads():
            os.setpriority(os.PRIO_PROCESS, tid, nice)
    except OSError as e:
        log.warning("nice %d refused (%s): running at %d", nice, e, os.getpriority(os.PRIO_PROCESS, 0))
        return False
    log.info("running at nice %d", nice)
    return True


def set_slice(slice_us: float, log: logging.Logger, calling_thread_only: bool = False) -> bool:
    """Ask the fair scheduler (EEVDF, Linux 6.12+) for a short slice for every thread of the
    process: the loop, and zenoh's threads, where messages are received and handled.

    Not a priority: the threads keep their nice value and their share of the CPU. A shorter slice
    gives a thread an earlier virtual deadline, so when it wakes on a busy core it preempts the
    task running there instead of waiting out that task's slice (the kernel's default: 0.7-3 ms,
    longer than a 1 kHz period). A kernel without it runs the threads as before.
    `calling_thread_only`: a bench's loop, leaving its process's other threads as they were."""
    nr = SCHED_SETATTR_NR.get(platform.machine())
    us = min(max(slice_us, SLICE_MIN_US), SLICE_MAX_US)
    if nr is None or os.sched_getscheduler(0) != os.SCHED_OTHER:
        log.warning("scheduler slice %.0f µs not set: not a fair-scheduled thread on a known CPU", us)
        return False
    attr = _SchedAttr(size=ctypes.sizeof(_SchedAttr), sched_policy=os.SCHED_OTHER,
                      sched_nice=os.getpriority(os.PRIO_PROCESS, 0), sched_runtime=round(us * 1e3))  # fmt: skip
    libc = ctypes.CDLL(None, use_errno=True)
    for tid in [0] if calling_thread_only else _threads():
        if libc.syscall(nr, tid, ctypes.byref(attr), 0) != 0:
            err = ctypes.get_errno()
            log.warning(
                "scheduler slice %.0f µs refused (%s): the kernel's default slice", us, os.strerror(err)
            )
            return False
    who = "the thread asks" if calling_thread_only else "the process's threads ask"
    log.info("%s for a %.0f µs scheduler slice", who, us)
    return True


def set_timer_slack(slack_us: float, log: logging.Logger) -> bool:
    """The calling thread's timer slack: how much later than asked the kernel may end a sleep to
    batch wake-ups (50 µs by default; a 1 kHz loop pays it every tick)."""
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_TIMERSLACK, max(round(slack_us * 1e3), 1), 0, 0, 0) != 0:
        log.warning("timer slack %.0f µs refused (%s)", slack_us, os.strerror(ctypes.get_errno()))
        return False
    log.info("loop thread's timer slack: %.0f µs", slack_us)
    return True


def thread_slice_ns(tid: int | None = None) -> int | None:
    """The slice the scheduler gives a thread of this process now (None where /proc does not say)."""
    try:
        with open(f"/proc/self/task/{tid or threading.get_native_id()}/sched") as f:
            for line in f:
                if line.startswith("se.slice"):
                    return int(line.split(":")[1])
    except OSError:
        return None
    return None


def set_loop_sched(realtime_priority: int, slice_us: float, timer_slack_us: float, log: logging.Logger,
                   calling_thread_only: bool = False) -> bool:  # fmt: skip
    """A service loop's scheduling as its config asks, the same for `bench loop` (whose floor is
    that of such a loop): SCHED_FIFO if a priority is given, else the slice hint; then the timer
    slack. False only when a realtime priority was asked for and refused."""
    realtime = True
    if realtime_priority > 0:
        realtime = set_realtime(realtime_priority, log)
    elif slice_us > 0:
        set_slice(slice_us, log, calling_thread_only)
    if timer_slack_us > 0:
        set_timer_slack(timer_slack_us, log)
    return realtime
