"""A run's summary from its recording alone: what `myolink up` prints, for runs that no
supervisor of ours watched (compose, several hosts, a colleague's file).

Each service's last `health/<service>` message gives its status, counters and gauges, as the
supervisor's summary has them; each service's `report(summary)` then adds its figures
(common/registry.py). Restarts and exit codes are the process manager's to know, so they are
absent here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from common import streams
from common.errors import UserError
from common.mcap_io import McapReader
from common.registry import command_modules

HEALTH_PREFIX = streams.HEALTH.name.removesuffix("*")


def add_service_reports(summary: dict[str, Any]) -> dict[str, Any]:
    """Every service's own figures (outcome, tracking, latency, ...) added to `summary`."""
    for module in command_modules().values():
        if hasattr(module, "report"):
            summary.update(module.report(summary))
    return summary


def summary_of_recording(path: str | Path) -> dict[str, Any]:
    """The `up` summary of the run recorded in `path`, from its messages alone."""
    reader = McapReader(path)
    last: dict[str, Any] = {}
    first_ns = last_ns = None
    rig = ""
    for m in reader.messages():
        first_ns = m.log_time_ns if first_ns is None else first_ns
        last_ns = m.log_time_ns
        name = m.key.split("/", 2)[-1]  # myolink/<rig>/<stream>
        if name.startswith(HEALTH_PREFIX):
            health = m.decode()
            last[health.service] = health
            rig = m.key.split("/")[1]
    if not last:
        raise UserError(f"{path}: no health messages: not a recording of myolink services")
    services = {
        name: {
            "status": h.status,
            "counters": h.counters,
            "gauges": {k: round(v, 3) for k, v in h.gauges.items()},
        }
        for name, h in sorted(last.items())
    }
    summary = {
        "rig": rig,
        "recording": str(path),
        "duration_s": round((last_ns - first_ns) / 1e9, 3),
        "complete": reader.report.complete,
        "services": services,
        "events": [],
    }
    return add_service_reports(summary)
