"""`myolink study scale`: the pure parts (rig counts, the saturation rule, a row from two rigs'
windows, the table)."""

from __future__ import annotations

import pytest

from common.errors import UserError
from common.latency import IMU_TO_JOINT, SEMG_TO_FINGER
from common.mcap_io import ChannelStats
from common.scale import (
    Limits,
    make_row,
    markdown,
    models_exist,
    parse_rig_counts,
    plot,
    saturation,
    window_of,
)


def snapshot(t_s: float, published: int, received: int, streams: dict, samples: dict | None = None) -> dict:
    return {"t_ns": int(t_s * 1e9), "published": published, "received": received, "streams": streams,
            "samples_ms": samples or {}, "skipped": 5 * published // 100}  # fmt: skip


def rig_window(
    semg_ms: list[float], imu_ms: list[float], lost_intents: int = 0, skipped_imu: int = 0
) -> dict:
    before = snapshot(1.0, 100, 50, {"sensors/emg": {"received": 10, "lost": 0},
                                     "sensors/imu/forearm": {"received": 5, "lost": 0}})  # fmt: skip
    after = snapshot(11.0, 10_100, 8_050, {"sensors/emg": {"received": 2_010, "lost": 7},
                                           "sensors/imu/forearm": {"received": 905, "lost": skipped_imu},
                                           "hand/intent": {"received": 2_000, "lost": lost_intents}},
                     {SEMG_TO_FINGER: semg_ms, IMU_TO_JOINT: imu_ms})  # fmt: skip
    return window_of(before, after)


def test_rig_counts_must_be_increasing_whole_numbers():
    assert parse_rig_counts("1,2,4,8") == [1, 2, 4, 8]
    for bad in ("", "0,1", "4,2", "1,1", "one"):
        with pytest.raises(UserError):
            parse_rig_counts(bad)


def test_a_window_is_the_difference_of_two_snapshots():
    w = rig_window([1.0], [2.0], lost_intents=3)
    assert w["dt_s"] == 10.0 and w["published"] == 10_000 and w["received"] == 8_000
    assert w["streams"]["sensors/emg"] == {"received": 2_000, "lost": 7}
    assert w["streams"]["hand/intent"] == {"received": 2_000, "lost": 3}  # new since the first snapshot


def test_a_row_pools_the_rigs_latency_and_adds_their_rates_and_losses():
    windows = [rig_window([1.0] * 50, [5.0] * 50, lost_intents=20, skipped_imu=100),
               rig_window([3.0] * 50, [7.0] * 50)]  # fmt: skip
    row = make_row(2, windows, {"router": 10.0, "rigs": 80.0, "study": 1.0, "machine": 150.0, "total": 91.0})
    assert row["flowing"] == 2 and row["window_s"] == 10.0
    assert row["latency_ms"][SEMG_TO_FINGER]["p50"] == 2.0 and row["latency_ms"][SEMG_TO_FINGER]["n"] == 100
    assert row["latency_ms"][IMU_TO_JOINT]["p99"] > 6.9
    assert row["msgs_per_s"] == {"published": 2_000, "received": 1_600}
    assert row["source_samples_skipped_per_s"] == 100  # 500 in 10 s, each rig
    # 20 intents lost out of 2 × 2 000 received; the sEMG blocks and IMU ticks behind no command apart
    assert row["lost"]["messages"] == 20 and row["lost"]["fraction"] == pytest.approx(20 / 4_020, abs=1e-6)
    assert row["imu_ticks_without_target"]["ticks"] == 100


def healthy() -> dict:
    windows = [rig_window([2.0] * 100, [8.0] * 100)]
    return make_row(1, windows, {"router": 10.0, "rigs": 60.0, "study": 1.0, "machine": 100.0, "total": 71.0})


def test_the_saturation_rule_names_each_limit_broken_and_passes_a_healthy_row():
    limits = Limits(max_loss_frac=0.01, max_p50_ms=20.0, max_p99_ms=100.0, max_cpu_frac=0.9)
    assert saturation(healthy(), limits, cores=2) == []
    row = healthy()
    row["lost"]["fraction"] = 0.02
    assert saturation(row, limits, 2) == ["loss 2.00 % > 1.00 %"]
    row = healthy()
    row["latency_ms"][IMU_TO_JOINT]["p99"] = 150.0
    assert saturation(row, limits, 2) == [f"{IMU_TO_JOINT} p99 150.0 ms > 100 ms"]
    row = healthy()
    row["latency_ms"][SEMG_TO_FINGER]["p50"] = 25.0
    assert saturation(row, limits, 2) == [f"{SEMG_TO_FINGER} p50 25.0 ms > 20 ms"]
    row = healthy()
    row["cpu_pct"]["total"] = 185.0
    assert saturation(row, limits, 2) == ["CPU 185 % ≥ 180 % (2 cores)"]
    assert saturation(row, limits, 4) == []
    row = make_row(2, [], healthy()["cpu_pct"])  # nobody flowed
    assert saturation(row, limits, 2)[0] == "only 0 of 2 rigs reached steady flow"


def test_the_table_has_a_line_per_rig_count_and_says_what_stopped_the_sweep():
    row = healthy()
    row.update(restarts=0, saturated=["loss 2.00 % > 1.00 %"])
    result = {"window_s": 10.0, "cores": 2, "loadavg_at_start": [3.0, 2.5, 2.0], "rows": [row],
              "stopped_by": {"rigs": 1, "reasons": row["saturated"]}}  # fmt: skip
    text = markdown(result)
    assert "| 1 | 2.0 / 2.0 | 8.0 / 8.0 |" in text
    assert "load average 3.00 / 2.50 / 2.00" in text
    assert text.rstrip().endswith("Stopped at 1 rigs: loss 2.00 % > 1.00 %.")


def test_sequence_numbers_show_holes_duplicates_and_restarts():
    st = ChannelStats()
    assert [st.see(s) for s in (5, 6, 9, 9, 2, 3)] == [0, 0, 2, 0, 0, 0]
    assert (st.count, st.lost, st.duplicates, st.restarts, st.first_seq) == (6, 2, 1, 1, 5)


def test_the_rigs_start_together_only_when_the_hand_trackers_models_exist(tmp_path):
    g, f = tmp_path / "gesture.json", tmp_path / "force.json"
    sets = ["--set", f'hand_tracker.gesture_model="{g}"', "--set", f'hand_tracker.force_model="{f}"']
    g.write_text("{}")
    assert not models_exist(sets)  # one of two: the first rig trains them alone
    f.write_text("{}")
    assert models_exist(sets)


def test_a_rig_count_where_nothing_flowed_still_gets_its_line_and_plot(tmp_path):
    row = make_row(1, [], {"router": 9.0, "rigs": 90.0, "study": 0.0, "machine": 200.0, "total": 99.0})
    row.update(restarts=0, saturated=saturation(row, Limits(), cores=2))
    result = {"window_s": 3.0, "cores": 2, "loadavg_at_start": [17.0, 17.0, 12.0], "rows": [row],
              "limits": {"max_p50_ms": 20.0, "max_p99_ms": 100.0}, "stopped_by": {"rigs": 1, "reasons": row["saturated"]}}  # fmt: skip
    assert "| 1 | – / – | – / – | 0 / 0 |" in markdown(result)
    assert plot(result, tmp_path / "scale.png").stat().st_size > 10_000
