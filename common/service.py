"""The one life cycle every service shares (docs/architecture.md, "Runtime conventions").

config → bus session → liveliness token → start() → fixed-rate step() loop with a health
publisher → stop() → session closed, also on SIGTERM/SIGINT. A service subclass only declares
its streams in start() and does its work in step(); algorithms live in pure modules beside it.
"""

from __future__ import annotations

import gc
import logging
import signal
import threading
import time
from typing import Any, ClassVar, Generic, TypeVar

import msgspec

from common import streams
from common.bus import Bus, BusConfig
from common.clock import now_ns
from common.config import section
from common.faults import FaultSpec
from common.messages import Health, LogRecord
from common.rate import RateLoop
from common.sched import set_cpus, set_loop_sched, set_nice

HEALTH_PERIOD_NS = 500_000_000


class ServiceConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Fields every service config has; each service's Config subclasses it."""

    rate_hz: float = 100.0
    # > 0: run the loop thread under SCHED_FIFO at this priority (needs root or CAP_SYS_NICE;
    # otherwise the service says so and runs as usual). For the 1 kHz loops on a busy machine,
    # and only with a core to spare (`cpus`, README "A core for the robot").
    realtime_priority: int = 0
    # the CPUs this service may run on (empty: any); with realtime_priority, give the robot a
    # core the other services are kept off, or a realtime loop starves them
    cpus: list[int] = []
    # the process's nice value: below 0 (root or CAP_SYS_NICE) the scheduler wakes its loop
    # sooner when the machine is busy; on full cores it then takes their time from the others
    # (the robot at -10: sEMG -> finger p99 0.5 s, docs/results.md)
    nice: int = 0
    # wake-up hints, no priority (common/sched.py): > 0 asks the fair scheduler for this slice for
    # every thread (the loop, zenoh's receivers), so a woken one preempts a running task sooner,
    # at the same CPU share (Linux 6.12+); and the timer slack the loop's sleeps may end late by
    # (the kernel's default: 50)
    slice_us: float = 0.0
    timer_slack_us: float = 0.0


C = TypeVar("C", bound=ServiceConfig)


class Service(Generic[C]):
    name: ClassVar[str]
    config_type: ClassVar[type[ServiceConfig]] = ServiceConfig

    def __init__(self, config: C, bus: Bus) -> None:
        self.config = config
        self.bus = bus
        self.log = logging.getLogger(f"myolink.{self.name}")
        self.finished = False  # a service with a natural end (replay) sets this to stop its loop

    def loop_rate_hz(self) -> float:
        """Rate of step(); a service may derive it from its config (acquisition: rate / block)."""
        return self.config.rate_hz

    def loop_anchor_ns(self) -> int | None:
        """A time step()'s ticks must fall on (mod one period), asked after start(): a source puts
        them where its blocks become due. None: ticks fall where the loop happens to start."""
        return None

    def wake_event(self) -> threading.Event | None:
        """An event, asked after start(), that the service's input callbacks set when an input
        must not wait for the next tick: the loop then steps at once (RateLoop.sleep). None: the
        loop steps on its ticks only."""
        return None

    def start(self) -> None:
        """Declare publishers, subscribers and ctl endpoints."""

    def step(self, now: int) -> None:
        """One tick of the fixed-rate loop."""

    def stop(self) -> None:
        """Release resources; the bus is still open."""

    def status(self) -> str:
        """'ok', or 'degraded' when inputs are stale or a sensor looks broken."""
        return "ok"

    def gauges(self) -> dict[str, float]:
        return {}

    def notes(self) -> list[str]:
        return []


class Runner:
    """Runs one service instance until stopped; owns the health publisher and the loop."""

    def __init__(self, service: Service, stop: threading.Event) -> None:
        self.service = service
        self.stop_event = stop
        self.started_ns = now_ns()
        self.loop = RateLoop(service.loop_rate_hz(), service.loop_anchor_ns())
        self._wake = service.wake_event()
        bus = service.bus
        self._health = bus.publisher(streams.HEALTH.at(service.name))
        bus.answer("status", lambda _req: msgspec.to_builtins(self.health()))
        bus.answer("faults", self._ctl_faults)

    def _ctl_faults(self, request: dict) -> dict:
        """{"faults": [FaultSpec, ...]} replaces this process's injected faults ([] clears them)."""
        faults = self.service.bus.faults
        if "faults" in request:
            faults.set(msgspec.convert(request["faults"], list[FaultSpec]))
            self.service.log.warning("injected faults now: %s", request["faults"])
        return {"faults": msgspec.to_builtins(faults.specs())}

    def health(self, status: str | None = None) -> Health:
        svc = self.service
        counters = svc.bus.counters.snapshot()
        counters["ticks"] = self.loop.tick  # the overruns' base (skipped ticks included)
        counters["overruns"] = self.loop.overruns
        counters["overruns_work"] = self.loop.overruns_work
        counters["early_wakes"] = self.loop.early_wakes  # steps between ticks, for an input
        work_p50, work_p99 = self.loop.work_us(50, 99)
        gauges = {
            "loop_rate_hz": self.loop.tick / max((now_ns() - self.loop.start_ns) / 1e9, 1e-9),
            "loop_late_us_mean": self.loop.mean_late_us(),
            "loop_late_us_max": self.loop.late_ns_max / 1e3,
            "loop_work_us_p50": work_p50,
            "loop_work_us_p99": work_p99,
        }
        for remote, clock in svc.bus.clocks.snapshot(now_ns()).items():  # offsets of the clocks it hears
            for name, value in clock.items():
                gauges[f"clock.{remote}.{name}"] = value
        gauges.update(svc.gauges())
        return Health(
            service=svc.name,
            status=status or svc.status(),
            uptime_s=(now_ns() - self.started_ns) / 1e9,
            counters=counters,
            gauges=gauges,
            notes=svc.notes(),
        )

    def run(self) -> None:
        svc = self.service
        if svc.config.cpus:
            set_cpus(svc.config.cpus, svc.log)
        if svc.config.nice:
            set_nice(svc.config.nice, svc.log)
        set_loop_sched(svc.config.realtime_priority, svc.config.slice_us, svc.config.timer_slack_us, svc.log)
        done = threading.Event()
        reporter = threading.Thread(target=self._report_health, args=(done,), name="health", daemon=True)
        reporter.start()
        while not (self.stop_event.is_set() or svc.finished):
            svc.step(now_ns())
            self.loop.sleep(self._wake)
        done.set()
        reporter.join(2.0)
        self._health.put(self.health(status="stopping"))

    def _report_health(self, done: threading.Event) -> None:
        """Health every HEALTH_PERIOD_NS, and stale subscriptions declared again, on a thread of
        their own: off the loop's tick (percentiles over thousands of work times, every counter)."""
        svc = self.service
        while True:
            try:
                self._health.put(self.health())
                svc.bus.resubscribe_stale(now_ns())
            except Exception:  # a gauge read mid-update must not end health for good
                svc.log.exception("health report failed")
            if done.wait(HEALTH_PERIOD_NS / 1e9):
                return


class BusLogHandler(logging.Handler):
    """This process's `myolink.*` log lines, INFO and above, on `log/<service>`: viewers show them
    (Foxglove's Log panel) and the recorder keeps them with the data they explain."""

    def __init__(self, bus: Bus, service: str, level: int = logging.INFO) -> None:
        super().__init__(level)
        self._pub = bus.publisher(streams.LOG.at(service))
        self._service = service
        self._lock = threading.Lock()
        self._inside = threading.local()  # a line logged while publishing one must not recurse

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(self._inside, "busy", False):
            return
        self._inside.busy = True
        try:
            with self._lock:
                self._pub.put(LogRecord(service=self._service, level=record.levelname,
                                        message=record.getMessage()[:2000], logger=record.name,
                                        file=record.pathname, line=record.lineno))  # fmt: skip
        except Exception:  # the log must never take the service down
            pass
        finally:
            self._inside.busy = False


def install_stop_signals(stop: threading.Event) -> None:
    def on_signal(signum: int, _frame: Any) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)


def run_service(service_cls: type[Service], tree: dict, *, source: str = "config") -> None:
    """Run `service_cls` with the merged config `tree` until SIGTERM/SIGINT."""
    rig = str(tree.get("rig", "default"))
    bus_config = section(tree, "bus", BusConfig, source)
    config = section(tree, service_cls.name, service_cls.config_type, source)
    stop = threading.Event()
    install_stop_signals(stop)
    log = logging.getLogger(f"myolink.{service_cls.name}")
    with Bus(bus_config, rig=rig, service=service_cls.name) as bus:
        to_bus = BusLogHandler(bus, service_cls.name)
        logging.getLogger("myolink").addHandler(to_bus)
        service = service_cls(config, bus)
        service.start()
        # what imports and start() made (45k objects in the robot) is never scanned again: a full
        # collection in the loop then takes ~0 ms instead of 46 ms (loaded machine, 2026-12-18)
        gc.freeze()
        runner = Runner(service, stop)
        bus.declare_alive()
        log.info("%s running on rig %r at %.0f Hz", service_cls.name, rig, service.loop_rate_hz())
        try:
            runner.run()
        finally:
            service.stop()
            time.sleep(0.05)  # let the last health message leave before the session closes
            logging.getLogger("myolink").removeHandler(to_bus)
    log.info("%s stopped", service_cls.name)
