"""Grasp-force estimators behind one interface (docs/algorithms.md), pure numpy.

Input is the force envelope x (250 ms moving average of the L2 norm of the band-passed
channels); output is newtons (or the recording's own units). `fit` takes a whole training
trace, `estimate` runs causally sample by sample with the estimator's state (only the
compensated model has any), so the same object serves offline evaluation and the live service.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

EPS = 1e-9


class ForceEstimator:
    name = "base"

    def fit(self, x: np.ndarray, force: np.ndarray) -> ForceEstimator:
        raise NotImplementedError

    def curve(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def estimate(self, x: np.ndarray) -> np.ndarray:
        """Causal estimate for consecutive envelope samples (stateless models: the curve)."""
        return self.curve(x)

    def reset(self) -> None:
        pass

    def estimate_from(self, features) -> np.ndarray:
        """Live path: pick this estimator's input from the FeatureStream output (envelope)."""
        return self.estimate(features.envelope)

    def to_dict(self) -> dict:
        return {"name": self.name, **{k: v for k, v in vars(self).items() if not k.startswith("_")}}


class Polynomial(ForceEstimator):
    def __init__(self, degree: int = 1, coef: list[float] | None = None) -> None:
        self.degree = degree
        self.coef = coef or []
        self.name = {1: "linear", 2: "quadratic"}.get(degree, f"poly{degree}")

    def fit(self, x, force):
        self.coef = np.polyfit(x, force, self.degree).tolist()
        return self

    def curve(self, x):
        return np.polyval(self.coef, x)


class Logarithmic(ForceEstimator):
    """R(x) = a·ln(x) + c (a·log_b is the same curve with another a)."""

    name = "log"

    def __init__(self, a: float = 0.0, c: float = 0.0, x_floor: float = EPS) -> None:
        self.a, self.c, self.x_floor = a, c, x_floor

    def fit(self, x, force):
        self.x_floor = max(float(np.percentile(x, 1)), EPS)
        A = np.column_stack([np.log(np.maximum(x, self.x_floor)), np.ones_like(x)])
        self.a, self.c = (float(v) for v in np.linalg.lstsq(A, force, rcond=None)[0])
        return self

    def curve(self, x):
        return self.a * np.log(np.maximum(x, self.x_floor)) + self.c

    def curve_at(self, x: float) -> float:
        """curve() for one sample, without numpy's per-call cost."""
        return self.a * math.log(max(x, self.x_floor)) + self.c

    def slope(self, x: float) -> float:
        return self.a / max(x, self.x_floor)


@dataclass
class CompensatorState:
    state: str = "transient"  # "transient" | "steady"
    x_star: float | None = None  # the last local maximum of the envelope


class SignChanges:
    """The zero-crossing rate of Δx over a sliding window of envelope samples, kept up to date
    in O(1) a sample (the live estimator runs at 1 kHz; numpy over the window each sample cost
    a quarter of the hand tracker's CPU).

    zcr = sign changes between consecutive non-zero Δx / (non-zero Δx − 1), as in the paper.
    """

    def __init__(self, window: int) -> None:
        self.window = window  # samples of x kept: window Δx
        self.x: deque[float] = deque()
        self.signs: deque[int] = deque()  # sign of each Δx in the window (0 kept for alignment)
        self.nonzero = 0
        self.changes = 0
        self._last_sign = 0  # the newest non-zero sign

    def push(self, x: float) -> None:
        xs = self.x
        if xs:
            d = x - xs[-1]
            sign = (d > 0) - (d < 0)
            self.signs.append(sign)
            if sign:
                self.changes += self._last_sign != 0 and sign != self._last_sign
                self._last_sign = sign
                self.nonzero += 1
        xs.append(x)
        if len(xs) > self.window + 1:
            xs.popleft()
            self._drop_oldest_sign()

    def _drop_oldest_sign(self) -> None:
        sign = self.signs.popleft()
        if not sign:
            return
        self.nonzero -= 1
        following = 0  # the next non-zero sign (a loop, not a generator: this runs every sample)
        for s in self.signs:
            if s:
                following = s
                break
        if following and following != sign:
            self.changes -= 1
        if not self.nonzero:
            self._last_sign = 0

    def zcr(self) -> float:
        return self.changes / (self.nonzero - 1) if self.nonzero > 1 else 0.0

    def rising(self) -> bool:
        return self.x[-1] > self.x[0]

    def __len__(self) -> int:
        return len(self.x)


class RunningPeak:
    """The maximum of the last `window` samples in O(1) amortised a sample (a monotonic deque):
    the release detector runs every sample at up to 2 kHz."""

    def __init__(self, window: int) -> None:
        self.window = window
        self._k = 0
        self._max: deque[tuple[int, float]] = deque()

    def push(self, x: float) -> None:
        k = self._k = self._k + 1
        while self._max and self._max[-1][1] <= x:
            self._max.pop()
        self._max.append((k, x))
        if self._max[0][0] <= k - self.window:
            self._max.popleft()

    def peak(self) -> float:
        return self._max[0][1] if self._max else 0.0


RELEASE_WINDOWS = 10  # the release detector looks 10 discriminator windows back (0.5 s at 50 ms)


class CompensatedLog(ForceEstimator):
    """The paper's model: the log curve while force builds up, the tangent at the last local
    maximum x* while a grip is held — so the estimate does not sink as the muscles fatigue.

    State discriminator over the last N samples of Δx: rising with a zero-crossing rate below ε
    is transient, anything else steady (the paper) — except a release: an envelope fallen by
    more than `release_drop` (60 %) below its peak of the last 0.5 s (RELEASE_WINDOWS windows) is
    transient too, so the output follows the log curve down instead of the tangent at x*, which
    lies above the concave curve and lagged far above the measured force after each release.
    Fatigue lowers the envelope by a few percent a second, far too slowly to count as a release.
    On the shared Myo + FSR set this gate is what keeps the compensation from being worse than
    the plain log on average; stricter gates (30–50 %) did better there but broke the synthetic
    fatigue hold, whose compensation relies on x* latched at an earlier peak (see
    docs/hand_tracker.md).

    The compensation is for fatigue during long constant holds. `fit` switches it on only where
    it lowers the error on the training trace compared with the plain curve (same rest level and
    clamps), so a recording without fatigue keeps the plain log (on the shared set it stayed on in
    1 of 16 recordings); unfitted or `compensate=True` it always runs, as in the paper.

    Real rigs are rarely tared and not always in newtons: below the dead zone δ (the hand at
    rest) the output is the rest force measured in training (`f_rest`, not 0), and the clamp
    [f_min, f_max] comes from the training force's range in its own units, widened by half the
    range above so that a harder grip than any in training is not cut off.
    """

    name = "log_compensated"

    def __init__(self, window: int = 50, zcr_eps: float = 0.2, dead_zone: float | None = None,
                 f_min: float | None = None, f_max: float | None = None, base: Logarithmic | None = None,
                 f_rest: float | None = None, release_drop: float = 0.6,
                 compensate: bool | None = None) -> None:  # fmt: skip
        self.window, self.zcr_eps, self.release_drop = window, zcr_eps, release_drop
        self.compensate = compensate
        self.dead_zone, self.f_min, self.f_max, self.f_rest = dead_zone, f_min, f_max, f_rest
        self.base = base or Logarithmic()
        self.reset()

    def fit(self, x, force):
        self.base.fit(x, force)
        rest = force <= np.percentile(force, 5) + 1e-9 * max(1.0, float(np.ptp(force)))
        if self.dead_zone is None:  # below the envelope seen at near-zero force: rest
            self.dead_zone = float(np.median(x[rest])) if rest.any() else 0.0
        if self.f_rest is None:
            self.f_rest = float(np.median(force[rest])) if rest.any() else float(np.min(force))
        lo, hi = float(np.min(force)), float(np.max(force))
        if self.f_min is None:
            self.f_min = lo
        if self.f_max is None:
            self.f_max = hi + 0.5 * (hi - lo)
        if self.compensate is None:  # on only where it beats the plain curve on the training trace
            self.compensate = True
            err_on = float(np.mean((self.estimate(x) - force) ** 2))
            self.compensate = False
            err_off = float(np.mean((self.estimate(x) - force) ** 2))
            self.compensate = err_on < err_off
            self.reset()
        return self

    def curve(self, x):
        return self.base.curve(x)

    def reset(self) -> None:
        self._st = CompensatorState()
        self._window = SignChanges(self.window)
        self._peak = RunningPeak(RELEASE_WINDOWS * self.window)

    @property
    def state(self) -> CompensatorState:
        return self._st

    def step(self, x: float) -> float:
        w = self._window
        w.push(x)
        self._peak.push(x)
        st = self._st
        if len(w.x) > 2:
            paper_transient = w.x[-1] > w.x[0] and w.zcr() < self.zcr_eps  # w.rising(), inlined
            released = x < (1.0 - self.release_drop) * self._peak.peak()
            st.state = "steady" if not (paper_transient or released) else "transient"
        if self.compensate is False or st.state == "transient" or st.x_star is None:
            st.x_star = x if st.x_star is None or st.state == "transient" else st.x_star
            f = self.base.curve_at(x)
        else:
            xs = st.x_star
            f = self.base.curve_at(xs) + self.base.slope(xs) * (x - xs)
        if x < (self.dead_zone or 0.0):
            st.x_star = None
            f = self.f_rest if self.f_rest is not None else 0.0
        lo = self.f_min if self.f_min is not None else -math.inf
        return min(max(f, lo), self.f_max if self.f_max is not None else math.inf)

    def estimate(self, x):
        return np.array([self.step(v) for v in np.asarray(x, dtype=float).tolist()])


class Ridge(ForceEstimator):
    """Ridge regression on per-channel MAVs (the dataset README's 0.84 reference)."""

    name = "ridge_mav"

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    def fit(self, X, force):
        X = np.atleast_2d(X)
        self.mean, self.scale = X.mean(axis=0), X.std(axis=0) + 1e-12
        Z = np.column_stack([(X - self.mean) / self.scale, np.ones(len(X))])
        reg = self.alpha * np.eye(Z.shape[1])
        reg[-1, -1] = 0
        self.w = np.linalg.solve(Z.T @ Z + reg, Z.T @ force)
        return self

    def curve(self, X):
        X = np.atleast_2d(X)
        return np.column_stack([(X - self.mean) / self.scale, np.ones(len(X))]) @ self.w

    def estimate_from(self, features) -> np.ndarray:
        return self.curve(features.mav_force)


def make_estimator(name: str, rate_hz: float = 1000.0) -> ForceEstimator:
    if name == "linear":
        return Polynomial(1)
    if name == "quadratic":
        return Polynomial(2)
    if name == "log":
        return Logarithmic()
    if name == "log_compensated":
        return CompensatedLog(window=max(3, round(0.05 * rate_hz)))
    if name == "ridge_mav":
        return Ridge()
    raise ValueError(f"unknown force estimator {name!r}")
