"""Butterworth design and streaming IIR filtering without scipy.signal.

Importing scipy.signal costs ~1.7 s of CPU, paid by every service at every start and restart,
which is what a saturated machine can least afford when the supervisor restarts a tracker.
The services only need Butterworth band/low-pass filters run block by block, so this module
designs them (analog prototype, bilinear transform, as scipy does) and runs a cascade of
second-order sections in state-space form: a block of n samples is four matrix products, not
a Python loop over samples (tests/test_iir.py checks both against scipy.signal).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

BLOCK = 64  # longest block done in one go; longer inputs are taken in pieces of this size


def butter_sos(order: int, cutoff_hz: float | tuple[float, float], fs: float,
               btype: Literal["lowpass", "highpass", "bandpass"] = "lowpass") -> np.ndarray:  # fmt: skip
    """Second-order sections (rows b0 b1 b2 1 a1 a2) of a digital Butterworth filter."""
    if order < 1:
        raise ValueError(f"order must be at least 1, got {order}")
    edges = np.atleast_1d(np.asarray(cutoff_hz, dtype=float))
    if btype == "bandpass" and edges.shape != (2,):
        raise ValueError("a band-pass filter needs two edges (low, high)")
    if btype != "bandpass" and edges.shape != (1,):
        raise ValueError(f"a {btype} filter needs one cutoff")
    if not (np.all(edges > 0) and np.all(edges < fs / 2)) or (btype == "bandpass" and edges[0] >= edges[1]):
        raise ValueError(f"cutoff {cutoff_hz} Hz must lie within (0, {fs / 2}) Hz and rise")
    warped = 2 * fs * np.tan(np.pi * edges / fs)  # pre-warped analog edges, rad/s
    prototype = np.exp(1j * np.pi * (2 * np.arange(1, order + 1) + order - 1) / (2 * order))
    if btype == "lowpass":
        analog = prototype * warped[0]
        zeros = -np.ones(order)
    elif btype == "highpass":
        analog = warped[0] / prototype
        zeros = np.ones(order)
    else:
        bw, centre = warped[1] - warped[0], np.sqrt(warped[0] * warped[1])
        half = prototype * bw / 2
        root = np.sqrt(half**2 - centre**2)
        analog = np.concatenate([half + root, half - root])
        zeros = np.concatenate([np.ones(order), -np.ones(order)])
    poles = (2 * fs + analog) / (2 * fs - analog)  # bilinear transform
    sos = _sections(poles, zeros)
    # unit gain where the analog prototype has it: DC, Nyquist, or the band's (warped) centre
    w = {"lowpass": 0.0, "highpass": np.pi}.get(btype)
    if w is None:
        w = 2 * np.arctan(np.sqrt(warped[0] * warped[1]) / (2 * fs))
    sos[0, :3] /= abs(_response(sos, w))
    return sos


def _sections(poles: np.ndarray, zeros: np.ndarray) -> np.ndarray:
    """Pair conjugate poles (and the real ones two by two) with two zeros each."""
    upper = sorted((p for p in poles if p.imag > 1e-12), key=lambda p: abs(p))
    real = sorted(float(p.real) for p in poles if abs(p.imag) <= 1e-12)
    denominators = [[1.0, -2 * p.real, abs(p) ** 2] for p in upper]
    while len(real) >= 2:
        a, b = real.pop(), real.pop()
        denominators.append([1.0, -(a + b), a * b])
    if real:
        denominators.append([1.0, -real.pop(), 0.0])
    zeros = sorted(zeros.real.tolist())
    numerators = []
    for den in denominators:
        count = 2 if den[2] != 0.0 else 1
        pair = [zeros.pop(0) if k % 2 == 0 else zeros.pop() for k in range(min(count, len(zeros)))]
        num = np.poly(pair) if pair else np.array([1.0])
        numerators.append(np.pad(num, (0, 3 - len(num))))
    return np.array([np.concatenate([b, a]) for b, a in zip(numerators, denominators, strict=True)])


def _response(sos: np.ndarray, w: float) -> complex:
    z = np.exp(-1j * w * np.arange(3))
    return complex(np.prod([(s[:3] @ z) / (s[3:] @ z) for s in sos]))


class SosFilter:
    """A cascade of second-order sections applied to successive blocks of a multichannel
    stream, state carried across calls. The state per channel has scipy's `sosfilt` layout
    (sections × 2, transposed direct form II)."""

    def __init__(self, sos: np.ndarray, channels: int = 1) -> None:
        sos = np.atleast_2d(np.asarray(sos, dtype=float))
        if sos.shape[1] != 6 or not np.allclose(sos[:, 3], 1.0):
            raise ValueError("sos rows must be (b0, b1, b2, 1, a1, a2)")
        self.sos = sos
        self.A, self.B, self.C, self.D = _state_space(sos)
        self.state = np.zeros((self.A.shape[0], channels))
        self._blocks: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}

    def reset(self, steady_input: np.ndarray | None = None) -> None:
        """Zero the state, or set the steady state for a constant input (no start-up transient)."""
        if steady_input is None:
            self.state[:] = 0.0
        else:
            x = np.linalg.solve(np.eye(self.A.shape[0]) - self.A, self.B)
            self.state = x[:, None] * np.asarray(steady_input, dtype=float)[None, :]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Filter a block (n, channels) and return it filtered (n, channels)."""
        x = np.asarray(x, dtype=float)
        out = np.empty_like(x)
        for start in range(0, len(x), BLOCK):
            u = x[start : start + BLOCK]
            obs, toeplitz, power, ctrl = self._block(len(u))
            out[start : start + len(u)] = obs @ self.state + toeplitz @ u
            self.state = power @ self.state + ctrl @ u
        return out

    def _block(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For n samples: y = obs·x0 + toeplitz·u and x_n = power·x0 + ctrl·u (cached per n)."""
        found = self._blocks.get(n)
        if found is None:
            A, B, C, D = self.A, self.B, self.C, self.D
            powers = [np.eye(A.shape[0])]
            for _ in range(n):
                powers.append(A @ powers[-1])
            obs = np.array([C @ powers[k] for k in range(n)])
            impulse = np.array([D] + [C @ powers[m - 1] @ B for m in range(1, n)])
            toeplitz = np.zeros((n, n))
            for k in range(n):
                toeplitz[k, : k + 1] = impulse[k::-1]
            ctrl = np.array([powers[n - 1 - j] @ B for j in range(n)]).T
            found = self._blocks[n] = (obs, toeplitz, powers[n], ctrl)
        return found


def _state_space(sos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The cascade as x' = A x + B u, y = C x + D u, each section's two states in sosfilt's order."""
    A, B, C, D = np.zeros((0, 0)), np.zeros(0), np.zeros(0), 1.0
    for b0, b1, b2, _, a1, a2 in sos:
        As = np.array([[-a1, 1.0], [-a2, 0.0]])
        Bs = np.array([b1 - a1 * b0, b2 - a2 * b0])
        Cs = np.array([1.0, 0.0])
        n = A.shape[0]
        A_new = np.zeros((n + 2, n + 2))
        A_new[:n, :n] = A
        A_new[n:, :n] = np.outer(Bs, C)
        A_new[n:, n:] = As
        A, B, C, D = A_new, np.concatenate([B, Bs * D]), np.concatenate([b0 * C, Cs]), b0 * D
    return A, B, C, D
