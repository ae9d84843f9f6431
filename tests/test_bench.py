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
    styles = ("zenoh", "zenoh_fifo", "zenoh_ring", "zenoh_poll")
    for name in ("tcp", *styles, "bus"):
        r = result[name]
        assert r["n"] + r["lost"] == 200
        assert 0 < r["p50_us"] <= r["p90_us"] <= r["p99_us"] <= r["max_us"]
    assert result["ratio_bus_vs_zenoh_p50"] == pytest.approx(
        result["bus"]["p50_us"] / result["zenoh"]["p50_us"], rel=1e-3
    )
    # "zenoh at its best" is the fastest receive style, and the ratio is against it
    best = min(result[k]["p50_us"] for k in styles)
    assert result[result["zenoh_fastest_style"]["p50"]]["p50_us"] == best
    assert result["ratio_bus_vs_zenoh_best_p50"] == pytest.approx(result["bus"]["p50_us"] / best, rel=1e-3)
    # shared memory: measured where this build has it (replies in shared memory counted), else said why
    shm = result["zenoh_shm"]
    assert (shm.get("n", 0) + shm.get("lost", 0) == 200) or "unavailable" in shm["note"]


@pytest.mark.integration
def test_the_payload_table_has_every_size_and_transport():
    out = subprocess.run(
        [sys.executable, "-m", "common.cli", "bench", "transport", "--channels", "8,64", "--n", "100", "--json"],
        cwd=REPO, capture_output=True, text=True, timeout=180, check=True,
    ).stdout  # fmt: skip
    sizes = json.loads(out)["sizes"]
    assert [sizes[c]["payload_bytes"] for c in ("8", "64")] == [1600, 12800]
    for c in ("8", "64"):
        assert all(
            sizes[c][k]["n"] + sizes[c][k]["lost"] == 100 for k in ("tcp", "zenoh", "zenoh_fifo", "bus")
        )


def test_loop_bench_counts_every_tick_whose_work_outlasts_the_period():
    from common.bench.loop import run_loop_bench

    quick = run_loop_bench(rate_hz=200.0, work_us=100.0, seconds=0.3)
    assert quick["ticks"] >= 55 and quick["wake_late"]["n"] > 0
    assert quick["overrun_rate"] == round(quick["overruns"] / quick["ticks"], 4)
    slow = run_loop_bench(rate_hz=200.0, work_us=6000.0, seconds=0.3)  # 6 ms of work, 5 ms period
    assert slow["overruns"] == slow["wake_late"]["n"]  # every step overran
    assert slow["ticks"] > slow["overruns"]  # and the ticks it skipped still count in the rate's base


def test_hot_path_steps_time_each_step_of_both_sides_warm_and_cold():
    """Figures are for `myolink bench hot-path` (full size); here: every step is there, and the
    whole receive path costs more than its cheapest step (the timing's own floor)."""
    from common.bench.hot_path import round_trip_steps

    r = round_trip_steps(calls=5, period_s=0.0005, number=5)
    steps = r["steps"]
    for name in ("send.encode_and_crc", "send.zenoh_put", "send.whole_put", "receive.decode",
                 "receive.clock_bound", "receive.whole_on_sample", "floor.empty_call"):  # fmt: skip
        assert steps[name]["warm_us"] > 0 and steps[name]["cold_us"] > 0
    assert steps["receive.whole_on_sample"]["warm_us"] > steps["floor.empty_call"]["warm_us"]
    assert r["payload_bytes"] > 1600  # 8×50 float32 and the header
