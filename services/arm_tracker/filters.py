"""Joint-command filters (pure, streaming): the paper's 10 Hz low-pass and a lower-delay One-Euro."""

from __future__ import annotations

import math

import numpy as np

from common.iir import SosFilter, butter_sos


class LowPass:
    """2nd-order Butterworth at `cutoff_hz` (the paper's 10 Hz): ~20 ms of group delay at 100 Hz."""

    name = "lowpass"

    def __init__(self, rate_hz: float, cutoff_hz: float = 10.0, n: int = 7) -> None:
        self._filter = SosFilter(butter_sos(2, cutoff_hz, rate_hz), channels=n)
        self._started = False
        self.n = n

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if not self._started:  # start settled on the first value: no ramp from zero
            self._filter.reset(steady_input=x)
            self._started = True
        return self._filter(x[None, :])[0]

    def reset(self) -> None:
        self._started = False


class OneEuro:
    """One-Euro filter (Casiez et al. 2012): heavy smoothing when still, little lag when moving.

    The cutoff rises with speed: f_c = min_cutoff + beta·|ẋ|, per joint.
    """

    name = "one_euro"

    def __init__(
        self, rate_hz: float, min_cutoff_hz: float = 1.5, beta: float = 0.5, d_cutoff_hz: float = 5.0
    ) -> None:
        self.dt = 1.0 / rate_hz
        self.min_cutoff, self.beta, self.d_cutoff = min_cutoff_hz, beta, d_cutoff_hz
        self._x: np.ndarray | None = None
        self._dx: np.ndarray | None = None

    def _alpha(self, cutoff: np.ndarray | float) -> np.ndarray | float:
        tau = 1.0 / (2 * math.pi * cutoff)
        return 1.0 / (1.0 + tau / self.dt)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        if self._x is None:
            self._x, self._dx = x.copy(), np.zeros_like(x)
            return x
        # joint by joint in plain floats (7 joints at 100 Hz: numpy's per-call cost was most of the
        # filter's), each value by the same operations in the same order as the array form:
        # dx = (x − x̂)/dt, d̂x += a_d·(dx − d̂x), f_c = min_cutoff + β·|d̂x|, x̂ += α(f_c)·(x − x̂)
        dt, a_d, alpha = self.dt, self._alpha(self.d_cutoff), self._alpha
        xs, prev, dxs = x.tolist(), self._x.tolist(), self._dx.tolist()
        dxs = [d + a_d * ((v - p) / dt - d) for v, p, d in zip(xs, prev, dxs, strict=True)]
        cut = [self.min_cutoff + self.beta * abs(d) for d in dxs]
        self._dx = np.array(dxs)
        self._x = np.array([p + alpha(c) * (v - p) for v, p, c in zip(xs, prev, cut, strict=True)])
        return self._x

    def reset(self) -> None:
        self._x = self._dx = None


class Passthrough:
    name = "none"

    def __init__(self, rate_hz: float) -> None:
        pass

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return x

    def reset(self) -> None:
        pass


FILTERS = {"lowpass": LowPass, "one_euro": OneEuro, "none": Passthrough}


def make_filter(name: str, rate_hz: float):
    try:
        return FILTERS[name](rate_hz)
    except KeyError:
        raise ValueError(f"unknown filter {name!r}; choose one of {', '.join(FILTERS)}") from None
