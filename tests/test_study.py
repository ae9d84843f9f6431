"""`myolink study latency`: sweep parsing, and a real two-run study on a small system."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from common.errors import UserError
from common.study import parse_sweep, run_args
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


@pytest.mark.integration
def test_a_study_runs_each_value_and_writes_table_and_plot(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "common.cli", "study", "latency", "--sweep", "fault.test/probe.delay_ms=0,20",
         "--services", "recorder,loadgen", "--duration", "4", "--out", str(tmp_path), "--json", "--no-progress"],
        cwd=REPO, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout)
    assert [r["value"] for r in result["runs"]] == ["0", "20"]
    assert (tmp_path / "study.md").exists() and (tmp_path / "study.png").stat().st_size > 10_000
    e2e = [json.loads((tmp_path / "study.json").read_text())["runs"][i]["recording"] for i in range(2)]
    from common.latency import analyse

    p50 = [analyse(f)["streams"]["test/probe"]["to_recorder_ms"]["p50"] for f in e2e]
    assert p50[1] - p50[0] > 15.0  # the injected 20 ms shows up where it was injected: on the link
