from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.procs import REPO


@pytest.mark.integration
def test_transport_bench_prints_all_three_transports_as_json():
    """Figures are for `myolink bench transport --json` (full size); here only its shape and honesty."""
    out = subprocess.run(
        [sys.executable, "-m", "common.cli", "bench", "transport", "--n", "200", "--warmup", "20", "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    result = json.loads(out)
    for name in ("tcp", "zenoh", "bus"):
        r = result[name]
        assert r["n"] + r["lost"] == 200
        assert 0 < r["p50_us"] <= r["p90_us"] <= r["p99_us"] <= r["max_us"]
    assert result["ratio_bus_vs_zenoh_p50"] == pytest.approx(
        result["bus"]["p50_us"] / result["zenoh"]["p50_us"], rel=1e-3
    )


def test_loop_bench_counts_every_tick_whose_work_outlasts_the_period():
    from common.bench.loop import run_loop_bench

    quick = run_loop_bench(rate_hz=200.0, work_us=100.0, seconds=0.3)
    assert quick["ticks"] >= 55 and quick["wake_late"]["n"] > 0
    assert quick["overrun_rate"] == round(quick["overruns"] / quick["ticks"], 4)
    slow = run_loop_bench(rate_hz=200.0, work_us=6000.0, seconds=0.3)  # 6 ms of work, 5 ms period
    assert slow["overruns"] == slow["wake_late"]["n"]  # every step overran
    assert slow["ticks"] > slow["overruns"]  # and the ticks it skipped still count in the rate's base
