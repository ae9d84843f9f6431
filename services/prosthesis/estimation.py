"""What LIA + MPC believes about its finger: the force it really feels, and the object's stiffness.

Two estimators, the paper's future work (Wu & Wu 2025, §6: a sensor model, online stiffness):

- `FilmForceEstimate` inverts the film's nominal response (its knee), puts the hysteresis back
  (half the play's width, by the direction the load moves), and pairs each new sample with the
  cylinder position of the moment it was taken (the sensor's rate and delay are known from its
  datasheet model), so that a 40–80 ms old reading is not mistaken for the force now.
- `StiffnessRls`: recursive least squares with forgetting on those aligned (x, F) pairs,
  F ≈ k·x + c: the local stiffness of an object whose stiffness nobody told the controller
  (±30 % between trials), which follows it as the object shifts in the hand.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from services.prosthesis.config import FilmSensorConfig
from services.prosthesis.cylinder import CONTROL_DT_S
from services.prosthesis.sensors import invert_film_response

MOVED_MM = 0.015  # the finger moved between two samples (the encoder reads 0.01 mm)


class FilmForceEstimate:
    def __init__(self, sensor: FilmSensorConfig) -> None:
        self.sensor = sensor
        age_s = (sensor.delay_samples + 0.5) / sensor.rate_hz  # mean age of the reading in hand
        self.lag_steps = max(0, round(age_s / CONTROL_DT_S))
        self.period_steps = max(1, round(1.0 / (sensor.rate_hz * CONTROL_DT_S)))
        self._since = 0
        self._x: deque[float] = deque(maxlen=self.lag_steps + 1)
        self._last: np.ndarray | None = None
        self._direction = 0.0
        self.force_n = 0.0
        self.x_mm = 0.0

    def reset(self) -> None:
        self._x.clear()
        self._last = None
        self._direction = 0.0

    def update(self, pressures_n: np.ndarray, x_now_mm: float) -> bool:
        """Take this period's readings; True when they hold a new sample (force_n, x_mm updated)."""
        self._x.append(x_now_mm)
        self._since += 1
        unchanged = self._last is not None and np.array_equal(pressures_n, self._last)
        if unchanged and self._since < self.period_steps:  # the same sample, held (or one that repeats)
            return False
        self._since = 0
        s = self.sensor
        force = invert_film_response(pressures_n, s.knee_n)
        total = float(force.sum())
        x_then = self._x[0]
        if self._last is not None and abs(x_then - self.x_mm) > MOVED_MM:
            self._direction = float(np.sign(x_then - self.x_mm))  # pressing in = loading the film
        width = s.hysteresis_n + s.hysteresis_rel * force
        self.force_n = total + self._direction * float(0.5 * width[force > 0].sum())
        self._last = pressures_n.copy()
        self.x_mm = x_then
        return True


MAX_COV_TRACE = 100.0


class StiffnessRls:
    """F ≈ k·(x − x0) + c by recursive least squares with forgetting factor `forget` per sample."""

    def __init__(self, forget: float = 0.9, k_min: float = 0.2, k0: float = 2.0) -> None:
        self.forget, self.k_min, self.k0 = forget, k_min, k0
        self.reset(0.0)

    def reset(self, x0_mm: float) -> None:
        """Contact at x0 with no force: the prior is a line through it with slope k0. The
        regressor is x − x0, which keeps the two parameters apart (x itself spans ~0.5 mm)."""
        self.x0 = x0_mm
        self.theta = np.array([self.k0, 0.0])  # slope (N/mm), force at x0 (N)
        self.cov = np.diag([10.0, 1.0])

    def observe(self, x_mm: float, force_n: float) -> None:
        phi = np.array([x_mm - self.x0, 1.0])
        p_phi = self.cov @ phi
        gain = p_phi / (self.forget + phi @ p_phi)
        self.theta = self.theta + gain * (force_n - phi @ self.theta)
        self.cov = (self.cov - np.outer(gain, p_phi)) / self.forget
        trace = float(np.trace(self.cov))
        if trace > MAX_COV_TRACE:  # a finger held still excites nothing: forgetting must not wind up
            self.cov *= MAX_COV_TRACE / trace

    @property
    def k(self) -> float:
        return max(float(self.theta[0]), self.k_min)
