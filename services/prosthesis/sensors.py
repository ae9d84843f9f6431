"""Thin-film pressure sensors, one per phalanx, with the real part's limits.

Range 5 g – 2 kg (0.049 – 19.6 N); a 10-bit reading over that range (~0.02 N steps), noise that
grows with load, and the low sensitivity of force-sensing resistors near first contact (the
response is F·(1 − e^(−F/knee)): a light touch reads far too low). A sensor can be made to fail (stuck at zero or
saturated) to test that the controller notices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FULL_SCALE_N = 19.6
THRESHOLD_N = 0.049
STEP_N = FULL_SCALE_N / 1023.0


@dataclass(frozen=True)
class SensorSpec:
    knee_n: float = 0.25
    noise_n: float = 0.01
    noise_rel: float = 0.01


def read_pressures(force_n: np.ndarray, rng: np.random.Generator, spec: SensorSpec = SensorSpec(),
                   faults: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """Sensor readings (N) for true contact forces; `faults` holds per-sensor 'ok'|'zero'|'saturated'."""
    f = np.maximum(force_n, 0.0)
    sensed = f * (1.0 - np.exp(-f / spec.knee_n))
    sensed = sensed + rng.normal(0.0, 1.0, f.shape) * (spec.noise_n + spec.noise_rel * sensed) * (f > 0)
    reading = np.round(np.clip(sensed, 0.0, FULL_SCALE_N) / STEP_N) * STEP_N
    reading[reading < THRESHOLD_N] = 0.0
    if faults is not None:
        reading[faults == "zero"] = 0.0
        reading[faults == "saturated"] = FULL_SCALE_N
    return reading
