"""`myolink study latency`: sweep parsing, and a real two-run study on a small system."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from common.errors import UserError
from common.study import Trial, mean_ci, parse_sweep, run_args
from tests.procs import REPO


def test_sweep_parsing_and_run_arguments():
    assert parse_sweep("fault.hand/intent.delay_ms=0,50,100") == (
        "fault.hand/intent.delay_ms",
        ["0", "50", "100"],
    )
    assert run_args("fault.hand/intent.delay_ms", "50") == ["--fault", "hand/intent:delay_ms=50"]
    assert run_args("acquisition.block_size", "10") == ["--set", "acquisition.block_size=10"]
    for bad in ("nothing", "x=", "fault.delay_ms=1"):
        with pytest.raises(UserError):
            parse_sweep(bad)


def test_the_confidence_interval_is_students_t_over_the_runs():
    ci = mean_ci([1.0, 2.0, 3.0])  # sd 1, t(0.975, 2) = 4.3027
    assert ci["mean"] == 2.0 and ci["n"] == 3 and abs(ci["ci95"] - 4.3027 / 3**0.5) < 1e-3
    assert mean_ci([5.0]) == {"mean": 5.0, "ci95": None, "n": 1}
    assert mean_ci([None, None])["mean"] is None
    assert (
        Trial("0", "5", 1).folder("fault.hand/intent.delay_ms", "x")
        == "run-fault.hand_intent.delay_ms=0,x=5-seed1"
    )


@pytest.mark.integration
def test_a_repeated_study_runs_each_value_and_seed_and_resumes_without_redoing(tmp_path):
    argv = [sys.executable, "-m", "common.cli", "study", "latency", "--sweep", "fault.test/probe.delay_ms=0,20",
            "--repeat", "2", "--jobs", "2", "--services", "recorder,loadgen", "--duration", "4", "--out", str(tmp_path),
            "--json", "--no-progress"]  # fmt: skip
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    assert [(r["value"], r["seed"]) for r in result["runs"]] == [("0", 0), ("0", 1), ("20", 0), ("20", 1)]
    assert [c["value"] for c in result["cells"]] == ["0", "20"]
    assert (tmp_path / "study.md").exists() and (tmp_path / "study.png").stat().st_size > 10_000
    from common.latency import analyse

    p50 = {(r["value"], r["seed"]): analyse(r["recording"])["streams"]["test/probe"]["to_recorder_ms"]["p50"]
           for r in result["runs"]}  # fmt: skip
    for seed in (0, 1):  # the injected 20 ms shows up where it was injected: on the link
        assert p50[("20", seed)] - p50[("0", seed)] > 15.0
    rows = sorted(tmp_path.glob("run-*/row.json"))
    assert len(rows) == 4
    stamps = [f.stat().st_mtime_ns for f in rows]
    again = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0, again.stderr[-2000:]
    assert [f.stat().st_mtime_ns for f in rows] == stamps  # read back, not run again
    assert json.loads(again.stdout)["cells"] == result["cells"]
