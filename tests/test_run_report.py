"""`myolink report`: a run's summary from its recording alone."""

from __future__ import annotations

import subprocess
import sys

import msgspec

from common import keys, streams
from common.mcap_io import McapWriter
from common.messages import ClockOffsets, Health
from common.run_report import summary_of_recording
from tests.procs import REPO

S = 1_000_000_000


def _write(path, messages) -> None:
    w = McapWriter(path)
    for i, (stream, msg, t) in enumerate(messages):
        w.write(keys.key("lab", stream), type(msg).__name__, msgspec.json.encode(msg), t, t, i)
    w.close()


def test_each_service_reads_as_its_last_health_and_the_robot_reports_its_outcome(tmp_path):
    def robot(held_s: float, t: int) -> tuple:
        gauges = {"grasped": 1.0, "lifted_m": 0.08, "held_s": held_s, "released_on_pedestal": 1.0}
        return (
            "health/robot",
            Health(service="robot", status="ok", gauges=gauges, counters={"published": 7}),
            t,
        )

    _write(tmp_path / "r.mcap", [robot(1.0, 1 * S), robot(11.5, 2 * S),
                                 ("health/recorder", Health(service="recorder", status="degraded"), 3 * S)])  # fmt: skip
    summary = summary_of_recording(tmp_path / "r.mcap")
    assert summary["rig"] == "lab" and summary["duration_s"] == 2.0
    assert summary["services"]["robot"]["counters"] == {"published": 7}
    assert summary["services"]["recorder"]["status"] == "degraded"
    outcome = summary["outcome"]
    assert outcome["held_s"] == 11.5 and outcome["grasped"] is True and outcome["dropped"] is False


def test_a_file_without_health_or_missing_exits_2_with_one_line(tmp_path):
    _write(tmp_path / "no_health.mcap", [(streams.CLOCK_OFFSETS.name, ClockOffsets(reference="recorder"), S)])
    for path in (tmp_path / "no_health.mcap", tmp_path / "missing.mcap"):
        done = subprocess.run([sys.executable, "-m", "common.cli", "report", str(path), "--json"],
                              cwd=REPO, capture_output=True, text=True, timeout=60)  # fmt: skip
        assert done.returncode == 2, done.stderr
        assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert str(path.name) in done.stderr
