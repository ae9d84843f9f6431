"""`myolink up`: every service as its own OS process on one machine, supervised.

The supervisor's own zenoh session listens on the hub endpoint; each child is a peer that listens
on a free loopback port and connects to the hub, and zenoh's gossip then meshes the peers
directly, so data never flows through the supervisor. Deaths are seen twice: the child's exit
code, and its liveliness token vanishing (a SIGKILLed process within milliseconds, a frozen one
after the 1 s lease).
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Literal

import msgspec

from common import streams
from common.bus import Bus, BusConfig
from common.clock import now_ns
from common.config import DEFAULT_RUN_DIR, fill_run_dir, section
from common.messages import Health

PR_SET_PDEATHSIG = 1
USER_ERROR_EXIT = 2  # `myolink` exits with 2 on a configuration or input error


class UpConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    services: list[str] = msgspec.field(
        default_factory=lambda: ["recorder", "loadgen"]
    )  # start order; stopped in reverse
    hub: str = "tcp/127.0.0.1:0"  # port 0: pick a free one
    # "hub": children are peers meshed through the supervisor's loopback hub (one machine);
    # "configured": children and supervisor use [bus] as given (client of a router, other hosts)
    topology: Literal["hub", "configured"] = "hub"
    run_dir: str = DEFAULT_RUN_DIR  # `{run_dir}` in any config string; {time} and {rig} filled in
    restart: Literal["never", "on-failure", "always"] = "on-failure"
    max_restarts: int = 5
    backoff_s: float = 0.5  # doubles after each restart of the same service
    backoff_max_s: float = 8.0
    stop_timeout_s: float = 5.0
    start_timeout_s: float = 10.0  # each child must show its liveliness token before the next starts
    # before any service starts: this machine's floor for a loop ticking as the robot's does
    # (`myolink bench loop` at its tick rate and wake-up hints), so the robot's overrun rate is
    # judged against the floor of the same run; 0 skips it
    floor_s: float = 5.0
    floor_work_us: float = 130.0  # busy work per tick, about the robot's step


class RecorderOut(msgspec.Struct):
    """The one recorder setting the supervisor reads: where the run's recording goes."""

    out: str = ""


def free_loopback_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def die_with_parent() -> None:
    """Child pre-exec: own process group (Ctrl-C goes to the supervisor only), and SIGTERM
    when the supervisor dies, so a killed `myolink up` never leaves orphans behind."""
    os.setpgrp()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


CLOCK_TICKS_PER_S = os.sysconf("SC_CLK_TCK")
CPU_SAMPLE_PERIOD_NS = 1_000_000_000


PAGE_MB = os.sysconf("SC_PAGE_SIZE") / 2**20
RSS_SETTLED_NS = 10_000_000_000  # a process's memory "at start": 10 s in, once it has imported and warmed up


def rss_mb(pid: int) -> float | None:
    """Resident memory of a live process (/proc/<pid>/statm), MiB; None once it is gone."""
    try:
        return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * PAGE_MB
    except (OSError, IndexError, ValueError):
        return None


def cpu_seconds(pid: int) -> float | None:
    """User + system CPU time of a live process so far (/proc/<pid>/stat), None once it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rpartition(")")[2].split()  # after the command name, which may hold spaces
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS_PER_S  # utime, stime


@dataclass
class CpuAccount:
    """A service's CPU time over all its processes (restarts included), sampled about once a
    second while each runs: at most the last second of each process is missed, and its shutdown
    is not counted, so the figure is the service at work. Its resident memory beside it: 10 s
    into the first process and at the last sample (a leak shows over a long run)."""

    done_s: float = 0.0  # processes that have ended
    current_s: float = 0.0  # the running one, at its last sample
    running_ns: int = 0  # wall time covered by the samples
    rss_mb_start: float | None = None
    rss_mb_end: float | None = None
    _last_sample_ns: int = 0
    _first_start_ns: int = 0

    def started(self, now: int) -> None:
        self.done_s += self.current_s
        self.current_s = 0.0
        self._last_sample_ns = now
        self._first_start_ns = self._first_start_ns or now

    def sample(self, pid: int, now: int, force: bool = False) -> None:
        if not force and now - self._last_sample_ns < CPU_SAMPLE_PERIOD_NS:
            return
        cpu = cpu_seconds(pid)
        if cpu is not None:
            self.current_s = cpu
            self.running_ns += now - self._last_sample_ns
            self._last_sample_ns = now
            rss = rss_mb(pid)
            if rss is not None:
                self.rss_mb_end = round(rss, 1)
                if self.rss_mb_start is None and now - self._first_start_ns >= RSS_SETTLED_NS:
                    self.rss_mb_start = self.rss_mb_end

    @property
    def total_s(self) -> float:
        return self.done_s + self.current_s

    def pct(self) -> float | None:
        """% of one core while it ran; None before a second of samples."""
        return round(100.0 * self.total_s / (self.running_ns / 1e9), 1) if self.running_ns > 0.5e9 else None


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    exit_codes: list[int] = field(default_factory=list)
    alive: bool = False  # liveliness token present
    next_start_ns: int = 0
    log_file: IO | None = None
    cpu: CpuAccount = field(default_factory=CpuAccount)


class Supervisor:
    def __init__(
        self, tree: dict, config_path: str | None, overrides: list[str], *, events_path: str = ""
    ) -> None:
        self.rig = str(tree.get("rig", "default"))
        self.up = section(tree, "up", UpConfig)
        self.tree = fill_run_dir({**tree, "run_dir": self.up.run_dir})
        self.bus_config = section(self.tree, "bus", BusConfig)
        self.run_dir = Path(self.tree["run_dir"])
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.start_ns = now_ns()
        self.events: list[dict[str, Any]] = []
        self._events_file = open(events_path, "a") if events_path else None  # noqa: SIM115
        self._lock = threading.Lock()
        self.health: dict[str, Health] = {}
        self.stopping = False
        hub = self.up.hub
        if hub.endswith(":0"):
            hub = f"{hub[:-2]}:{free_loopback_port()}"
        self.hub = hub
        # every child files its outputs under this run's folder (`{run_dir}` in its config)
        meshing = ['bus.mode="peer"', 'bus.listen=["tcp/127.0.0.1:0"]', f'bus.connect=["{hub}"]']
        child_overrides = [
            *overrides,
            *(meshing if self.up.topology == "hub" else []),
            f'rig="{self.rig}"',
            f"run_dir={json.dumps(str(self.run_dir))}",
        ]
        self.children: dict[str, Child] = {}
        for name in self.up.services:
            argv = [sys.executable, "-m", "common.cli", "run", name]
            if config_path:
                argv += ["--config", config_path]
            for o in child_overrides:
                argv += ["--set", o]
            self.children[name] = Child(name, argv, self.run_dir / "logs" / f"{name}.log")

    # -- events -----------------------------------------------------------------------------------
    def event(self, kind: str, service: str = "", stamp_ns: int | None = None, **detail: Any) -> None:
        t = now_ns() if stamp_ns is None else stamp_ns
        e = {
            "t_s": round((t - self.start_ns) / 1e9, 4),
            "stamp_ns": t,
            "event": kind,
            "service": service,
            **detail,
        }
        with self._lock:
            self.events.append(e)
            if self._events_file:
                self._events_file.write(json.dumps(e) + "\n")
                self._events_file.flush()

    def _on_alive(self, service: str, alive: bool, stamp_ns: int) -> None:
        child = self.children.get(service)
        if child is None:
            self.event("alive" if alive else "lost", service, stamp_ns, managed=False)
            return
        child.alive = alive
        if alive:
            self.event("alive", service, stamp_ns, pid=child.proc.pid if child.proc else None)
            return
        running = child.proc is not None and child.proc.poll() is None
        # still running but no longer answering its lease: frozen (SIGSTOP, deadlock, partition)
        self.event("lost", service, stamp_ns, process_running=running, stopping=self.stopping)

    def _on_health(self, msg: Health) -> None:
        self.health[msg.service] = msg

    # -- processes --------------------------------------------------------------------------------
    def _spawn(self, child: Child) -> None:
        child.log_path.parent.mkdir(parents=True, exist_ok=True)
        child.log_file = open(child.log_path, "ab")  # noqa: SIM115
        child.proc = subprocess.Popen(
            child.argv, stdout=child.log_file, stderr=subprocess.STDOUT, preexec_fn=die_with_parent
        )
        child.cpu.started(now_ns())
        self.event("started", child.name, pid=child.proc.pid, restarts=child.restarts)

    def _wait_alive(self, child: Child) -> None:
        """Start in order (the recorder first, so it misses nothing the sources send)."""
        deadline = now_ns() + int(self.up.start_timeout_s * 1e9)
        while not child.alive and now_ns() < deadline:
            if child.proc is None or child.proc.poll() is not None:
                return
            time.sleep(0.01)
        if not child.alive:
            self.event("start_timeout", child.name)

    def _reap(self, child: Child, now: int) -> None:
        rc = child.proc.poll() if child.proc else None
        if child.proc is None or rc is None:
            return
        child.exit_codes.append(rc)
        self.event("exited", child.name, pid=child.proc.pid, returncode=rc)
        child.proc = None
        if child.log_file:
            child.log_file.close()
        policy = self.up.restart
        wants = policy == "always" or (policy == "on-failure" and rc != 0)
        if rc == USER_ERROR_EXIT:  # bad config or data: restarting cannot help, the log says why
            self.event("gave_up", child.name, reason=f"configuration or input error, see {child.log_path}")
            return
        if self.stopping or not wants:
            return
        if child.restarts >= self.up.max_restarts:
            self.event("gave_up", child.name, restarts=child.restarts)
            return
        delay = min(self.up.backoff_s * 2**child.restarts, self.up.backoff_max_s)
        child.restarts += 1
        child.next_start_ns = now + int(delay * 1e9)
        self.event("restart_scheduled", child.name, delay_s=delay)

    def poll(self) -> None:
        now = now_ns()
        for child in self.children.values():
            if child.proc is not None:
                child.cpu.sample(child.proc.pid, now)
            self._reap(child, now)
            if (
                child.proc is None
                and child.next_start_ns
                and now >= child.next_start_ns
                and not self.stopping
            ):
                child.next_start_ns = 0
                self._spawn(child)

    def kill(self, service: str, sig: int = signal.SIGKILL) -> int:
        """Send `sig` to a child (fault injection); returns its pid."""
        child = self.children[service]
        if child.proc is None:
            raise RuntimeError(f"{service} is not running")
        os.kill(child.proc.pid, sig)
        self.event("signal", service, pid=child.proc.pid, signal=signal.Signals(sig).name)
        return child.proc.pid

    def process_fault(self, fault: Any, thaw: list[tuple[float, str]], elapsed: float) -> None:
        """Kill a child (the restart policy brings it back) or freeze it until elapsed + for_s."""
        sig = signal.SIGKILL if fault.action == "kill" else signal.SIGSTOP
        self.event("process_fault", fault.service, action=fault.action, for_s=fault.for_s)
        try:
            self.kill(fault.service, sig)
        except (RuntimeError, KeyError, ProcessLookupError) as e:
            self.event("fault_skipped", fault.service, reason=str(e))
            return
        if fault.action == "freeze":
            thaw.append((elapsed + fault.for_s, fault.service))

    # -- life cycle -------------------------------------------------------------------------------
    def __enter__(self) -> Supervisor:
        cfg = self.bus_config
        if self.up.topology == "hub":
            cfg = msgspec.structs.replace(cfg, mode="peer", listen=[self.hub], connect=[])
        self.bus = Bus(cfg, rig=self.rig, service="supervisor")
        try:
            self.bus.watch_alive(self._on_alive)
            self.bus.subscribe(streams.HEALTH, self._on_health, trace=False)
            self.event("up", hub=self.hub, run_dir=str(self.run_dir), services=list(self.children))
            for child in self.children.values():
                self._spawn(child)
                self._wait_alive(child)
        except BaseException:
            self.shutdown()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()

    def shutdown(self) -> None:
        if self.stopping:
            return
        self.stopping = True
        for child in reversed(list(self.children.values())):
            self._stop_child(child)
        self.event("down")
        self.bus.close()
        if self._events_file:
            self._events_file.close()

    def _stop_child(self, child: Child) -> None:
        proc = child.proc
        if proc is None:
            return
        if proc.poll() is None:
            child.cpu.sample(proc.pid, now_ns(), force=True)  # the service at work, not its shutdown
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGCONT)  # a frozen child cannot handle SIGTERM
                proc.terminate()
            try:
                proc.wait(self.up.stop_timeout_s)
            except subprocess.TimeoutExpired:
                self.event("stop_timeout", child.name, pid=proc.pid)
                proc.kill()
                proc.wait()
        self._reap(child, now_ns())

    def alive_count(self) -> int:
        return sum(1 for c in self.children.values() if c.alive)

    def summary(self) -> dict[str, Any]:
        services = {}
        for name, c in self.children.items():
            h = self.health.get(name)
            services[name] = {
                "restarts": c.restarts,
                "exit_codes": c.exit_codes,
                "log": str(c.log_path),
                "status": h.status if h else "unknown",
                "counters": h.counters if h else {},
                "gauges": {k: round(v, 3) for k, v in (h.gauges if h else {}).items()},
                "cpu_pct": c.cpu.pct(),
                "cpu_s": round(c.cpu.total_s, 2),
                "rss_mb_start": c.cpu.rss_mb_start,
                "rss_mb_end": c.cpu.rss_mb_end,
            }
        out = section(self.tree, "recorder", RecorderOut).out if "recorder" in self.children else ""
        recording = Path(out) if out else None
        return {
            "rig": self.rig,
            "run_dir": str(self.run_dir),
            "duration_s": round((now_ns() - self.start_ns) / 1e9, 3),
            "recording": str(recording) if recording is not None and recording.exists() else None,
            "services": services,
            "cpu": self.cpu_summary(),
            "events": self.events,
        }

    def cpu_summary(self) -> dict[str, Any]:
        """The whole system's CPU in % of one core over the run: the services, and this process
        (the supervisor, and on one machine the loopback hub every message goes through)."""
        wall_s = (now_ns() - self.start_ns) / 1e9
        own = resource.getrusage(resource.RUSAGE_SELF)
        services_s = sum(c.cpu.total_s for c in self.children.values())
        return {
            "total_pct": round(100.0 * (services_s + own.ru_utime + own.ru_stime) / wall_s, 1),
            "services_pct": round(100.0 * services_s / wall_s, 1),
            "supervisor_pct": round(100.0 * (own.ru_utime + own.ru_stime) / wall_s, 1),
            "cores": os.cpu_count(),
        }


def _robot_loop(tree: dict[str, Any]) -> tuple[float, float, float]:
    """The robot's tick rate and wake-up hints (slice_us, timer_slack_us), from the registry: the
    service says how fast it ticks (RobotService.loop_rate_hz), common/ does not know. Without a
    robot service installed: a plain 1 kHz loop."""
    from common.registry import load_service, service_names

    if "robot" not in service_names():
        return 1000.0, 0.0, 0.0
    cls = load_service("robot")
    config = section(tree, "robot", cls.config_type)
    return cls(config, None).loop_rate_hz(), config.slice_us, config.timer_slack_us  # no bus: rate only


def run_up(
    tree: dict,
    config_path: str | None,
    overrides: list[str],
    *,
    duration_s: float,
    events_path: str = "",
    progress: bool = True,
    process_faults: list | None = None,
) -> dict[str, Any]:
    """Start everything, supervise until `duration_s` passes (0 = until Ctrl-C), return a summary.
    `process_faults` (common/fault_scenario.py) are carried out at their times after start."""
    from tqdm import tqdm

    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    up = section(tree, "up", UpConfig)
    floor = None
    if up.floor_s > 0:  # while nothing of ours runs yet
        from common.bench.loop import run_loop_bench

        rate_hz, slice_us, slack_us = _robot_loop(tree)  # the floor of a loop scheduled as the robot's
        floor = run_loop_bench(rate_hz, up.floor_work_us, up.floor_s, 0, slice_us, slack_us)
    with Supervisor(tree, config_path, overrides, events_path=events_path) as sup:
        bar = tqdm(
            total=duration_s or None,
            unit="s",
            disable=not progress,
            mininterval=0.5,
            bar_format="{l_bar}{bar}| {n:.0f}/{total_fmt} s {postfix}"
            if duration_s
            else "{elapsed} {postfix}",
        )
        t0 = time.monotonic()
        last_bar = 0.0
        pending = sorted(process_faults or [], key=lambda f: f.at_s)
        thaw: list[tuple[float, str]] = []
        while not stop.is_set():
            elapsed = time.monotonic() - t0
            if duration_s and elapsed >= duration_s:
                break
            while pending and elapsed >= pending[0].at_s:
                sup.process_fault(pending.pop(0), thaw, elapsed)
            for item in [t for t in thaw if elapsed >= t[0]]:
                thaw.remove(item)
                with contextlib.suppress(RuntimeError, ProcessLookupError):
                    sup.kill(item[1], signal.SIGCONT)
            sup.poll()
            if elapsed - last_bar >= 0.5:
                bar.update(elapsed - bar.n)
                restarts = sum(c.restarts for c in sup.children.values())
                bar.set_postfix_str(f"alive {sup.alive_count()}/{len(sup.children)} restarts {restarts}")
                last_bar = elapsed
            time.sleep(0.01)
        bar.close()
        sup.shutdown()
        return {**sup.summary(), "loop_floor": floor}
