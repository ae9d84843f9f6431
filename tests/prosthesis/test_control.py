"""LIA, MPC and the finger life cycle, on the pure modules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.prosthesis.config import PlantConfig
from services.prosthesis.control import FingerController, clamp_target
from services.prosthesis.cylinder import CylinderSpec
from services.prosthesis.evaluate import errors, run_trial
from services.prosthesis.lia import LiaParams, LinearIterativeApproximator
from services.prosthesis.mpc import CylinderMpc
from services.prosthesis.objects import OBJECTS


@pytest.mark.parametrize("k1", [0.0, 0.5, 1.0])
def test_lia_on_a_linear_spring_reaches_the_target_in_one_step(k1):
    x0, k = 4.0, 3.0  # contact at 4 mm, 3 N/mm
    force = lambda x: k * (x - x0)  # noqa: E731
    lia = LinearIterativeApproximator(LiaParams(k1=k1, max_step_mm=100.0))
    lia.reset(x0)
    for x in (4.2, 4.3):  # two samples on the spring
        lia.observe(force(x), x)
    x_next = lia.predict(2.5)
    assert force(x_next) == pytest.approx(2.5, abs=1e-9)


def test_mpc_reaches_a_reachable_position_and_keeps_its_constraints():
    spec = CylinderSpec()
    a = spec.a()
    mpc = CylinderMpc(a, spec.stroke_mm, max_step_mm=0.25)
    x, u_prev = 5.0, 5.0
    for _ in range(200):
        u = mpc.solve(x, 7.0, u_prev)
        assert 0.0 <= u <= spec.stroke_mm
        assert abs((1 - a) * (u - x)) <= 0.25 + 1e-6
        x, u_prev = a * x + (1 - a) * u, u
    assert x == pytest.approx(7.0, abs=0.01)
    assert mpc.solve(15.9, 40.0, 15.9) <= spec.stroke_mm  # beyond the stroke: clamped


def test_mpc_keeps_stroke_and_speed_constraints_on_every_step_of_a_closed_loop_run():
    trial = run_trial(OBJECTS["silica_gel_column"], "mpc", "varying", seconds=6.0)
    spec = CylinderSpec()
    a = spec.a()
    assert np.all(trial.u >= 0.0)
    strokes = np.array([10.0, 16, 16, 16, 16])
    assert np.all(trial.u <= strokes + 1e-9)
    # each command asks the cylinder for at most its rated speed over one period
    x_before = np.vstack([np.zeros((1, 5)), trial.x[:-1]])
    tracking = trial.t > 2.0
    assert np.all(np.abs((1 - a) * (trial.u - x_before))[tracking] <= 0.25 + 0.02)  # + encoder rounding


def test_target_clamping():
    assert clamp_target(math.nan, 8.0) == (None, "target_nan")
    assert clamp_target(-1.0, 8.0) == (0.0, "target_negative")
    assert clamp_target(20.0, 8.0) == (8.0, "target_clamped")
    assert clamp_target(3.0, 8.0) == (3.0, "")


def _pressing_finger() -> tuple[FingerController, float]:
    ctl = FingerController(CylinderSpec())
    x = 0.0
    while ctl.phase != "track":  # approach until the sensor feels something at 5 mm
        force = max(x - 5.0, 0.0) * 4.0
        u = ctl.step(2.0, x, np.array([0.0, force, 0.0]))
        x = min(u, x + 0.25)
    return ctl, x


def test_a_sensor_stuck_at_zero_while_pressed_falls_back_to_position_hold():
    ctl, x = _pressing_finger()
    x += 1.0  # well past contact
    commands = [ctl.step(2.0, x, np.zeros(3)) for _ in range(10)]
    assert ctl.phase == "fault" and ctl.fault == "sensor_stuck_zero"
    assert commands[-1] == commands[-2] == pytest.approx(x)  # holds where it was
    assert ctl.step(0.0, x, np.zeros(3)) == 0.0 and ctl.phase == "open"  # a release still works


def test_a_saturated_sensor_falls_back_to_position_hold():
    ctl, x = _pressing_finger()
    for _ in range(3):
        u = ctl.step(2.0, x, np.array([0.0, 19.6, 0.0]))
    assert ctl.phase == "fault" and ctl.fault == "sensor_saturated" and u == pytest.approx(x)


def test_lia_mpc_tracks_a_constant_target_on_the_sponge_within_the_goal_without_the_bench_faults():
    trial = run_trial(OBJECTS["sponge"], "mpc", "constant", seconds=8.0, plant=PlantConfig.ideal())
    assert errors(trial, settle_s=2.5)["rmse"] < 0.3  # the first goal for soft objects (the paper: 0.42 N)
