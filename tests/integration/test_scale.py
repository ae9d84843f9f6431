"""`myolink study scale` for real: two rigs through one secured router (TLS, client certificates,
per-rig users and rules), each its own supervisor and services on its own prefix, and the sweep
stopping at the first rig count that saturates."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from common.latency import IMU_TO_JOINT, SEMG_TO_FINGER
from tests.procs import REPO


@pytest.mark.integration
def test_two_rigs_through_one_secured_router_give_a_row_and_the_sweep_stops_where_it_saturates(
    tmp_path, trained_models
):
    g, f = trained_models / "gesture.json", trained_models / "force.json"
    argv = [sys.executable, "-m", "common.cli", "study", "scale", "--rigs", "2,4", "--window", "2", "--settle", "0.5",
            "--start-timeout", "120",  # ~15 s on a quiet machine; a starved one may need far more
            "--max-cpu-frac", "0.0001",  # any CPU at all saturates: the sweep must stop after 2 rigs
            "--out", str(tmp_path), "--json", "--no-progress", "--secure",
            "--set", f'hand_tracker.gesture_model="{g}"', "--set", f'hand_tracker.force_model="{f}"']  # fmt: skip
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    [row] = result["rows"]
    assert result["secure"] and row["rigs"] == 2 and row["flowing"] == 2  # both stand-ins, each on its prefix
    assert result["stopped_by"]["rigs"] == 2 and result["stopped_by"]["reasons"][-1].startswith("CPU")
    for path in (SEMG_TO_FINGER, IMU_TO_JOINT):
        assert row["latency_ms"][path]["n"] > 10 and row["latency_ms"][path]["p50"] > 0
    seen = row["lost"]["by_stream"]
    assert seen["hand/intent"]["received"] > 0 and seen["sensors/emg"]["received"] > 0
    assert seen["arm/joint_target"]["received"] > 0
    assert row["msgs_per_s"]["received"] > 0 and row["cpu_pct"]["router"] > 0
    assert set(row["service_cpu_pct"]) == {"acquisition", "hand_tracker", "arm_tracker", "actuator_stub"}
    assert (tmp_path / "scale.md").read_text().count("\n| 2 |") == 1
    assert (tmp_path / "scale.png").stat().st_size > 10_000
