"""Fault scenarios: what goes wrong, when, and what the system must still do (docs/architecture.md, "Testing").

A scenario file (deploy/faults/*.toml) holds bus faults (`[[faults]]`, common/faults.py),
process faults the supervisor carries out (`[[process]]`: kill or freeze a service at a time),
the run's length, and `[expect]`: the outcome that must hold. `myolink up --scenario FILE`
runs it and adds `expectations` to its summary (each: expected, actual, ok); tests/faults asserts
them, and the run's recording stays in its run folder for the post-mortem.
"""

from __future__ import annotations

import signal
from pathlib import Path
from typing import Any, Literal

import msgspec

from common import streams
from common.config import ConfigError
from common.faults import FaultSpec


class ProcessFault(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    at_s: float
    service: str
    action: Literal["kill", "freeze"]  # SIGKILL (the supervisor restarts it) | SIGSTOP for for_s
    for_s: float = 2.0  # a freeze's length; for a kill, the expected downtime (judging windows)


class Expect(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    grasped: bool | None = None
    dropped: bool | None = None
    released_on_pedestal: bool | None = None  # where the run ends: the cylinder stands there again
    cube_dropped: bool | None = None
    min_lifted_m: float | None = None
    min_held_s: float | None = None
    held_through_faults: bool | None = None  # the cylinder lifted and in the hand at every robot
    # state from each process fault until the service is back (its for_s)
    min_pinch_held_s: float | None = None  # the cube between index and thumb, both pressing
    max_force_rmse_n: float | None = None
    max_grasp_force_n: float | None = None  # measured contact force: never crushed
    max_commanded_force_n: float | None = None  # what the hand controller applied, after limits
    max_force_estimate_rmse_n: float | None = None  # the hand tracker's estimate vs the true force
    max_gesture_delay_ms: float | None = None  # slowest settled gesture decision after a change
    max_joint_speed_ratio: float | None = None  # of the joint velocity limits, around each process
    # fault: from the signal to `recovery_window_s` after the service is back (smooth recovery)
    recovery_window_s: float = 5.0
    corrupted_rejected_by: list[str] = []  # each of these counted every corrupted message
    min_restarts: dict[str, int] = {}


class FaultScenario(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    description: str = ""
    duration_s: float = 60.0
    faults: list[FaultSpec] = []
    process: list[ProcessFault] = []
    expect: Expect = msgspec.field(default_factory=Expect)


def load(path: str | Path) -> FaultScenario:
    try:
        scenario = msgspec.toml.decode(Path(path).read_bytes(), type=FaultScenario)
    except FileNotFoundError:
        raise ConfigError(f"fault scenario {path} does not exist") from None
    except (msgspec.DecodeError, msgspec.ValidationError) as e:
        raise ConfigError(f"fault scenario {path}: {e}") from None
    for f in scenario.faults:
        f.validate()
    return scenario


SIGNALS = {"kill": signal.SIGKILL, "freeze": signal.SIGSTOP}


def _get(summary: dict, *path: str) -> Any:
    node: Any = summary
    for p in path:
        node = node.get(p) if isinstance(node, dict) else None
    return node


def check(expect: Expect, summary: dict) -> dict[str, dict]:
    """Each expectation with what the run did; `ok` False where it fell short."""
    out: dict[str, dict] = {}

    def add(name: str, expected: Any, actual: Any, ok: bool) -> None:
        out[name] = {"expected": expected, "actual": actual, "ok": bool(ok)}

    outcome = summary.get("outcome", {})
    for name in ("grasped", "dropped", "released_on_pedestal", "cube_dropped"):
        want = getattr(expect, name)
        if want is not None:
            add(name, want, outcome.get(name), outcome.get(name) == want)
    bounds = [("min_lifted_m", ("outcome", "lifted_m"), 1), ("min_held_s", ("outcome", "held_s"), 1),
              ("min_pinch_held_s", ("outcome", "pinch_held_s"), 1),
              ("max_force_rmse_n", ("force", "rmse_n"), -1), ("max_grasp_force_n", ("force", "max_grasp_n"), -1),
              ("max_commanded_force_n", ("force", "max_desired_n"), -1),
              ("max_force_estimate_rmse_n", ("force", "desired_vs_truth_rmse_n"), -1),
              ("max_gesture_delay_ms", ("gesture", "delay_ms", "max"), -1)]  # fmt: skip
    for name, path, sign in bounds:
        want = getattr(expect, name)
        if want is not None:
            actual = _get(summary, *path)
            add(name, want, actual, actual is not None and sign * (actual - want) >= 0)
    faults = [e for e in summary.get("events", []) if e["event"] == "process_fault"]
    recording = summary.get("recording")
    if expect.max_joint_speed_ratio is not None:
        windows = [
            (e["stamp_ns"], e["stamp_ns"] + int((e["for_s"] + expect.recovery_window_s) * 1e9))
            for e in faults
        ]
        around = around_faults(recording, windows) if recording and windows else None
        actual = around and around["max_joint_speed_ratio"]
        add("max_joint_speed_ratio", expect.max_joint_speed_ratio, actual,
            actual is not None and actual <= expect.max_joint_speed_ratio)  # fmt: skip
    if expect.held_through_faults is not None:
        windows = [(e["stamp_ns"], e["stamp_ns"] + int(e["for_s"] * 1e9)) for e in faults]
        around = around_faults(recording, windows) if recording and windows else None
        actual = around and around["held_fraction"]
        add("held_through_faults", expect.held_through_faults, actual,
            actual is not None and (actual == 1.0) == expect.held_through_faults)  # fmt: skip
    services = summary.get("services", {})
    corrupted = sum(s["counters"].get("faults.corrupted", 0) for s in services.values())
    for svc in expect.corrupted_rejected_by:
        rejected = services.get(svc, {}).get("counters", {}).get("rejected.integrity", 0)
        add(
            f"{svc} rejected every corrupted message",
            corrupted,
            rejected,
            corrupted > 0 and rejected == corrupted,
        )
    for svc, n in expect.min_restarts.items():
        got = services.get(svc, {}).get("restarts", 0)
        add(f"{svc} restarted", f">= {n}", got, got >= n)
    return out


def around_faults(recording: str, windows: list[tuple[int, int]]) -> dict[str, float] | None:
    """Over the robot states received within the windows (the recorder's clock, which the
    supervisor shares on one host): the largest |joint velocity| / limit, and the fraction of
    states with the cylinder lifted and pressed by the hand. None without a state in any window."""
    import numpy as np

    from common.arm_model import VELOCITY_LIMIT_RAD_S
    from common.mcap_io import McapReader, of_streams
    from common.world.scenario import LIFT_MIN_M

    reader = McapReader(recording)
    limit = np.array(VELOCITY_LIMIT_RAD_S)
    worst, held, states, z0 = 0.0, 0, 0, None
    for m in reader.messages(only=of_streams(streams.ROBOT_STATE.name)):
        t = m.log_time_ns - reader.report.wall_minus_monotonic_ns
        inside = any(a <= t <= b for a, b in windows)
        if not inside and z0 is not None:
            continue
        state = m.decode()
        if z0 is None:
            z0 = state.object_pos_m["cylinder"][2]  # where it rests before the task
        if inside:
            states += 1
            worst = max(worst, float((np.abs(np.array(state.joint_vel_rad_s)) / limit).max()))
            lifted = state.object_pos_m["cylinder"][2] - z0 > LIFT_MIN_M
            held += lifted and state.grasp_force_n > 0.0
    if not states:
        return None
    return {"max_joint_speed_ratio": worst, "held_fraction": round(held / states, 4)}
