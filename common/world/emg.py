"""Synthetic sEMG: band-limited noise whose amplitude follows muscle activation (pure, streaming).

Per channel: amplitude-modulated noise (20–450 Hz) with a gesture-specific spatial pattern,
mixed by crosstalk, plus baseline noise and mains hum. Force and activation are tied by a
logarithmic-looking curve (force = Fmax·log(1+β·a)/log(1+β)), and a fatigue factor lowers the
amplitude while a grasp force is held constant (the force stays) — the effect the hand
tracker's steady-state compensation exists for.
"""

from __future__ import annotations

import msgspec
import numpy as np

from common.iir import SosFilter, butter_sos

GESTURE_INDEX = {"rest": 0, "power": 1, "pinch": 2, "open": 3}
FORCE_MAX_N = {"power": 35.0, "pinch": 15.0}


class EmgModelConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    n_channels: int = 8
    rate_hz: float = 1000.0
    band_hz: list[float] = msgspec.field(default_factory=lambda: [20.0, 450.0])
    full_scale_mv: float = 1.0  # RMS at full activation
    log_beta: float = 12.0  # curvature of the force–activation curve
    open_activation: float = 0.35
    grasp_shape_activation: float = 0.12  # shaping the hand for a grasp activates before force builds
    rest_activation: float = 0.02
    activation_tau_s: float = 0.04  # muscle activation dynamics
    electromechanical_delay_s: float = 0.03  # EMG leads force
    fatigue_per_s: float = 0.015  # amplitude decay rate while holding a constant force
    recovery_per_s: float = 0.2
    crosstalk: float = 0.15  # fraction leaking into each neighbouring channel
    baseline_noise_mv: float = 0.008
    mains_hz: float = 50.0
    mains_mv: float = 0.01
    channel_gain_spread: float = 0.2  # per-electrode gain variation


def activation_for_force(force_n: np.ndarray, gesture: str, beta: float) -> np.ndarray:
    """Inverse of force = Fmax·log(1+β·a)/log(1+β)."""
    fmax = FORCE_MAX_N.get(gesture)
    if fmax is None:
        return np.zeros_like(force_n)
    frac = np.clip(force_n / fmax, 0.0, 1.0)
    return ((1.0 + beta) ** frac - 1.0) / beta


def spatial_patterns(n_channels: int) -> np.ndarray:
    """(4 gestures, C) weights: electrodes around the forearm, each gesture centred elsewhere."""
    angles = 2 * np.pi * np.arange(n_channels) / n_channels
    centres = {"rest": (0.0, 3.0), "power": (0.3, 1.2), "pinch": (1.9, 0.55), "open": (np.pi + 0.4, 0.9)}
    out = np.zeros((4, n_channels))
    for g, (c, width) in centres.items():
        d = np.angle(np.exp(1j * (angles - c)))
        out[GESTURE_INDEX[g]] = 0.12 + 0.88 * np.exp(-((d / width) ** 2))
    return out


class EmgGenerator:
    """Streams sEMG for given per-sample drive (gesture, force, holding); state carries across calls."""

    def __init__(self, cfg: EmgModelConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        c = cfg.n_channels
        lo, hi = cfg.band_hz
        hi = min(hi, 0.45 * cfg.rate_hz)
        sos = butter_sos(4, (lo, hi), cfg.rate_hz, "bandpass")
        self._band = SosFilter(sos, c)
        # unit-RMS normalisation of the filtered noise
        probe = SosFilter(sos)(np.random.default_rng(1).standard_normal((200_000, 1)))[:, 0]
        self._noise_gain = 1.0 / float(np.std(probe[1000:]))
        self.patterns = spatial_patterns(c)
        mix = np.eye(c)
        for i in range(c):
            mix[i, (i - 1) % c] += cfg.crosstalk
            mix[i, (i + 1) % c] += cfg.crosstalk
        self._mix = mix
        self._gains = 1.0 + cfg.channel_gain_spread * (rng.random(c) - 0.5) * 2
        self._mains_phase = rng.random(c) * 2 * np.pi
        self._alpha = 1.0 - np.exp(-1.0 / (cfg.activation_tau_s * cfg.rate_hz))
        # first-order activation dynamics (a one-pole smoother), per gesture
        self._envelope = SosFilter(np.array([[self._alpha, 0.0, 0.0, 1.0, self._alpha - 1.0, 0.0]]), 4)
        self.fatigue = 1.0

    def target_activations(self, gesture: str, force_n: np.ndarray) -> np.ndarray:
        """The activation each force of one gesture needs (open and rest: fixed levels)."""
        if gesture == "open":
            return np.full(len(force_n), self.cfg.open_activation)
        if gesture == "rest":
            return np.zeros(len(force_n))
        a = activation_for_force(force_n, gesture, self.cfg.log_beta)
        return np.maximum(a, self.cfg.grasp_shape_activation)

    def generate(
        self, first_index: int, gestures: list[str], lead_force_n: np.ndarray, holding: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Samples (n, C) in mV and the effective activation (n,) for n consecutive samples.

        `lead_force_n` is the force the muscles will produce after the electromechanical delay;
        `holding` marks samples where a constant grasp force is held (fatigue accrues).
        """
        cfg = self.cfg
        n = len(gestures)
        dt = 1.0 / cfg.rate_hz
        target = np.zeros((n, 4))
        column = np.fromiter((GESTURE_INDEX[g] for g in gestures), dtype=np.intp, count=n)
        for g in set(gestures):  # one gesture's samples at a time
            rows = np.flatnonzero(column == GESTURE_INDEX[g])
            target[rows, GESTURE_INDEX[g]] = self.target_activations(g, np.asarray(lead_force_n)[rows])
        env = self._envelope(target)  # first-order activation dynamics, state carried across blocks
        fatigue = np.empty(n)
        f = self.fatigue
        for i in range(n):
            f = f - cfg.fatigue_per_s * f * dt if holding[i] else f + cfg.recovery_per_s * (1.0 - f) * dt
            fatigue[i] = f
        self.fatigue = f
        env = env * fatigue[:, None]
        env[:, 0] = np.maximum(env[:, 0], cfg.rest_activation)
        amp = env @ self.patterns
        act = env.max(axis=1)
        noise = self.rng.standard_normal((n, cfg.n_channels))
        band = self._band(noise)
        muscle = amp * band * self._noise_gain * cfg.full_scale_mv
        x = muscle @ self._mix.T * self._gains
        t = (first_index + np.arange(n)) * dt
        x += cfg.mains_mv * np.sin(2 * np.pi * cfg.mains_hz * t[:, None] + self._mains_phase)
        x += cfg.baseline_noise_mv * self.rng.standard_normal((n, cfg.n_channels))
        return x.astype(np.float32), act
