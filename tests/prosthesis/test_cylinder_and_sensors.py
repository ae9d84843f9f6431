from __future__ import annotations

import math

import numpy as np
import pytest

from services.prosthesis.config import FilmSensorConfig
from services.prosthesis.cylinder import Cylinders, CylinderSpec
from services.prosthesis.sensors import FULL_SCALE_N, FilmSensors


def test_cylinder_follows_the_first_order_law_below_its_speed_limit():
    spec = CylinderSpec(speed_mm_s=1e6, deadband_mm=0.0)
    cyl = Cylinders([spec])
    for _ in range(10):
        cyl.step(np.array([1.0]), 0.001)
    expected = 1.0 - spec.a(0.01)  # x(k+1) = a·x + (1 − a)·u from x = 0 over 10 ms
    assert cyl.x[0] == pytest.approx(expected, rel=1e-9)


def test_cylinder_respects_speed_stroke_and_deadband():
    spec = CylinderSpec()
    cyl = Cylinders([spec])
    for _ in range(100):
        before = cyl.x.copy()
        cyl.step(np.array([100.0]), 0.001)
        assert cyl.x[0] - before[0] <= spec.speed_mm_s * 0.001 + 1e-12
    assert cyl.x[0] == pytest.approx(2.5)  # 0.1 s at 25 mm/s
    for _ in range(2000):
        cyl.step(np.array([100.0]), 0.001)
    assert spec.stroke_mm - spec.deadband_mm <= cyl.x[0] <= spec.stroke_mm
    at = cyl.x.copy()
    cyl.step(at - 0.02, 0.001)  # inside the ±0.03 mm deadband: no motion
    assert cyl.x[0] == at[0]


def test_pressure_sensor_range_threshold_and_low_sensitivity_near_contact():
    spec = FilmSensorConfig(
        noise_n=0.0, noise_rel=0.0, hysteresis_n=0.0, hysteresis_rel=0.0, sensitivity_spread=0.0
    )
    sensors = FilmSensors((4,), spec, np.random.default_rng(0))
    r = sensors.sense(np.array([0.2, 0.8, 2.0, 50.0]))
    assert r[0] == 0.0  # below the film's threshold
    assert 0.0 < r[1] < 0.8 * 0.8  # a light touch reads far too low
    assert abs(r[2] - 2.0) < 0.15
    assert r[3] == pytest.approx(spec.full_scale_n, abs=sensors.step_n)
    faults = np.array(["zero", "ok", "saturated", "ok"], dtype=object)
    sensors.update(0.0, np.array([1.0, 1.0, 1.0, 1.0]))
    r = sensors.read(faults)
    assert r[0] == 0.0 and r[2] == FULL_SCALE_N
    assert math.isclose(FULL_SCALE_N, 2 * 9.8)
