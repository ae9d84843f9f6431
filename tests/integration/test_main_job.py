"""The main job: `myolink up` with every service as its own process, faults injected mid-hold."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from common import streams
from common.arm_model import VELOCITY_LIMIT_RAD_S
from common.bus import Bus, BusConfig
from common.messages import RobotState
from tests.procs import REPO, read_events, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def event(events, kind, service=""):
    return next(
        (e for e in read_events(events) if e["event"] == kind and (not service or e["service"] == service)),
        None,
    )


def test_grasp_lift_hold_release_survives_tracker_kills(tmp_path, trained_models):
    models = trained_models
    events = tmp_path / "events.jsonl"
    proc = subprocess.Popen(
        [sys.executable, "-m", "common.cli", "up", "--duration", "60", "--json", "--no-progress", "--events", str(events),
         "--rig", "main", "--set", f'up.run_dir="{tmp_path / "run"}"', "--set", "up.floor_s=2",
         "--set", f'hand_tracker.gesture_model="{models / "gesture.json"}"',
         "--set", f'hand_tracker.force_model="{models / "force.json"}"'],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    states: list[RobotState] = []
    bus = None
    try:
        wait_until(lambda: event(events, "alive", "acquisition"), 60, "all services up")
        hub = event(events, "up")["hub"]
        bus = Bus(BusConfig(listen=["tcp/127.0.0.1:0"], connect=[hub]), rig="main", service="observer")
        bus.subscribe(streams.ROBOT_STATE, states.append)
        z0 = None

        def lift() -> float:
            nonlocal z0
            if not states:
                return 0.0
            z = states[-1].object_pos_m["cylinder"][2]
            z0 = z0 if z0 is not None else states[0].object_pos_m["cylinder"][2]
            return z - z0

        wait_until(lambda: lift() > 0.05, 40, "the cylinder lifted")
        time.sleep(2.0)  # into the constant-force hold
        pid = event(events, "started", "hand_tracker")["pid"]
        os.kill(pid, signal.SIGKILL)
        t_kill = len(states)
        wait_until(
            lambda: any(s.hand_mode == "hold" for s in states[t_kill:]), 5, "robot notices the stale intent"
        )
        gap = [s for s in states[t_kill:] if s.hand_mode == "hold"]
        assert all(s.desired_force_n >= 2.0 for s in gap), "kept at least f_min while the intent was stale"
        assert lift() > 0.03, "the object is still held"
        wait_until(lambda: states[-1].hand_mode == "tracking", 20, "hand tracker restarted and tracking")
        pid = event(events, "started", "arm_tracker")["pid"]
        os.kill(pid, signal.SIGKILL)
        t_arm = len(states)
        wait_until(lambda: any(s.arm_mode == "hold" for s in states[t_arm:]), 5, "arm holds")
        # 30 s: a restart's imports (~2 s of CPU) on a saturated 2-core machine have left the
        # acquisition >100 ms behind for ~15 s, so the tracker rightly held off on stale IMU data
        t_kill_arm = time.monotonic()
        wait_until(
            lambda: states[-1].arm_mode == "tracking", 30, "arm tracker restarted (calibration reloaded)"
        )
        print(f"\narm tracking resumed {time.monotonic() - t_kill_arm:.1f} s after the kill")
        after = states[t_arm:]
        qd = np.abs(np.array([s.joint_vel_rad_s for s in after])).max(axis=0)
        assert np.all(qd <= 1.2 * np.array(VELOCITY_LIMIT_RAD_S)), f"joint velocity spike on recovery: {qd}"
        # (by now the scenario may have placed the object: `dropped` below says it never fell)
    finally:
        if bus is not None:
            bus.close()
        out, _err = proc.communicate(timeout=120)
    summary = json.loads(out)
    robot = summary["services"]["robot"]["gauges"]
    print(f"\noutcome: { ({k: robot[k] for k in ('grasped', 'lifted_m', 'held_s', 'dropped')}) }")
    assert (
        robot["grasped"] == 1.0
        and robot["lifted_m"] >= 0.05
        and robot["held_s"] >= 15  # of ~20 s lifted (wall time)
        and robot["dropped"] == 0.0
    )
    # the report's figures are there (their values are for `myolink up --json` on a quiet machine)
    assert summary["loop"]["floor_overrun_rate"] is not None and summary["loop"]["overrun_rate"] is not None
    assert summary["force"]["hold_rmse_pct"] is not None and summary["force"]["peak_ratio"] is not None
    assert summary["tracking"]["joint_rmse_deg"]["mean"] > 0
    assert summary["services"]["hand_tracker"]["restarts"] == 1
    assert summary["services"]["arm_tracker"]["restarts"] == 1
    # the same run's summary from its recording alone (`myolink report`, for runs we did not supervise)
    recorded = subprocess.run([sys.executable, "-m", "common.cli", "report", summary["recording"], "--json"],
                              cwd=REPO, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert recorded.returncode == 0, recorded.stderr[-2000:]
    from_file = json.loads(recorded.stdout)
    flags = ("grasped", "dropped", "released_on_pedestal", "cube_dropped")
    assert {k: from_file["outcome"][k] for k in flags} == {k: summary["outcome"][k] for k in flags}
    assert abs(from_file["outcome"]["held_s"] - summary["outcome"]["held_s"]) < 1.0
    assert from_file["latency"]["end_to_end_ms"] == summary["latency"]["end_to_end_ms"]
    check_recording_in_foxglove(tmp_path / "run" / "recording.mcap", tmp_path)


def check_recording_in_foxglove(path, tmp_path) -> None:
    """The main job's recording as Foxglove reads it: every channel's schema through its parser,
    JSON messages through ajv, the 3D scene decoded, its transforms against MuJoCo within 1 mm."""
    from tests.interop.recording import read_as_foxglove, transform_errors_mm

    seen = read_as_foxglove(path)
    topics = seen["topics"]
    bad = {
        t: (v.get("error"), v.get("firstInvalid"))
        for t, v in topics.items()
        if not v["parsed"] or v["invalid"]
    }
    assert bad == {}
    for view in ("view/tf", "view/scene", "view/emg", "view/log", "view/prosthesis"):
        assert any(t.endswith(view) and v["messages"] > 0 for t, v in topics.items()), (view, sorted(topics))
    layout = json.loads((REPO / "deploy" / "foxglove" / "layout.json").read_text())
    used = {v["value"].split(".")[0] for cfg in layout["configById"].values() for v in cfg.get("paths", [])}
    used |= set(layout["configById"]["3D!scene"]["topics"]) | {
        layout["configById"]["RosOut!log"]["topicToRender"]
    }
    missing = {u for u in used if u.replace("myolink/default/", "myolink/main/", 1) not in topics}
    assert missing == set(), "the shipped layout names topics the main job does not record"
    errors = transform_errors_mm(path, seen["tf"])
    print(f"\nFoxglove read {len(topics)} channels, {sum(v['messages'] for v in topics.values())} messages; "
          f"3D transforms vs MuJoCo: {len(errors)} body positions, max {errors.max():.4f} mm")  # fmt: skip
    assert len(errors) > 100 and errors.max() < 1.0
