"""Thin-film pressure sensors, one per phalanx, with the bench part's faults (Wu & Wu 2025, §6).

The paper names its sensors as its first source of error: film force-sensing resistors of low
sensitivity, whose smallest registered force already moves the object. The model, in the order a
force goes through it (parameters in `FilmSensorConfig`):

1. hysteresis: a play operator of width `hysteresis_n + hysteresis_rel·F` on the force (the
   polymer creeps: a film reads low while loading and high while unloading, ~10 % for FSRs);
2. sensitivity: each sensor's gain is drawn once in 1 ± `sensitivity_spread` (seeded), and the
   response is F·(1 − e^(−F/knee)), so a light touch reads far too low;
3. noise: `noise_n + noise_rel·F` white, only under load;
4. the ADC: `bits` over the full scale (quantisation), nothing below `threshold_n`, clipped at
   the full scale; sampled at `rate_hz` and delivered `delay_samples` samples late (zero-order
   hold in between: the 100 Hz controller sees the same sample twice at 50 Hz).

A sensor can be made to fail (stuck at zero or saturated) to test that the controller notices.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from services.prosthesis.config import FilmSensorConfig

FULL_SCALE_N = 19.6  # 2 kg: the fault detector's saturation level


def film_response(force_n: np.ndarray, knee_n: float) -> np.ndarray:
    """The nominal film's static reading for a force: F·(1 − e^(−F/knee)) (0 where F ≤ 0)."""
    f = np.maximum(force_n, 0.0)
    if knee_n <= 0:
        return f
    return f * (1.0 - np.exp(-f / knee_n))


def invert_film_response(reading_n: np.ndarray, knee_n: float) -> np.ndarray:
    """The force that reads `reading_n` on the nominal film (Newton iterations on the response)."""
    r = np.maximum(np.asarray(reading_n, dtype=float), 0.0)
    if knee_n <= 0:
        return r
    f = r + knee_n * np.exp(-r / knee_n)  # a start above the root: the response is convex there
    for _ in range(6):
        e = np.exp(-f / knee_n)
        g = f * (1.0 - e) - r
        dg = 1.0 - e + (f / knee_n) * e
        f = np.maximum(f - g / np.maximum(dg, 1e-9), 0.0)
    return np.where(r > 0, f, 0.0)


def play(state: np.ndarray, value: np.ndarray, width: np.ndarray) -> np.ndarray:
    """The play (backlash) operator: the output moves only once the input pushes it by width/2."""
    half = 0.5 * width
    return np.minimum(np.maximum(state, value - half), value + half)


class FilmSensors:
    """All of a hand's film sensors, stateful (hysteresis, sample-and-hold, delay), seeded."""

    def __init__(self, shape: tuple[int, ...], spec: FilmSensorConfig, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self.gain = 1.0 + rng.uniform(-1.0, 1.0, shape) * spec.sensitivity_spread
        self.step_n = spec.full_scale_n / (2**spec.bits - 1)
        self._hyst = np.zeros(shape)
        self._period_s = 1.0 / spec.rate_hz
        self._next_sample_s = 0.0
        self._pipeline: deque[np.ndarray] = deque([np.zeros(shape)] * (spec.delay_samples + 1))

    def sense(self, force_n: np.ndarray) -> np.ndarray:
        """One sample of every sensor for the true forces now, without delay or hold."""
        s = self.spec
        f = np.maximum(force_n, 0.0)
        if not f.any():  # nothing pressed (an open hand): every reading is 0, the play still moves
            half = 0.5 * s.hysteresis_n
            self._hyst = np.minimum(np.maximum(self._hyst, -half), half)
            self.rng.normal(0.0, 1.0, f.shape)  # the noise draw all the same: the seeded stream goes on
            return np.zeros(f.shape)
        self._hyst = play(self._hyst, f, s.hysteresis_n + s.hysteresis_rel * f)
        loaded = np.maximum(self._hyst, 0.0) * (f > 0)
        sensed = self.gain * film_response(loaded, s.knee_n)
        sensed = sensed + self.rng.normal(0.0, 1.0, f.shape) * (s.noise_n + s.noise_rel * sensed) * (f > 0)
        reading = np.round(np.clip(sensed, 0.0, s.full_scale_n) / self.step_n) * self.step_n
        reading[reading < s.threshold_n] = 0.0
        return reading

    def due(self, time_s: float) -> bool:
        """Whether the ADC's period has come round: `update` would take a sample."""
        return time_s + 1e-9 >= self._next_sample_s

    def update(self, time_s: float, force_n: np.ndarray) -> None:
        """Called at the physics rate: takes a sample when the ADC's period has come round."""
        if self.due(time_s):
            self._next_sample_s += self._period_s
            self._pipeline.append(self.sense(force_n))
            self._pipeline.popleft()

    def read(self, faults: np.ndarray | None = None) -> np.ndarray:
        """What the controller gets now: the sample taken `delay_samples` samples ago."""
        reading = self._pipeline[0].copy()
        if faults is not None:
            reading[faults == "zero"] = 0.0
            reading[faults == "saturated"] = FULL_SCALE_N
        return reading
