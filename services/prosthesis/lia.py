"""Linear iterative approximator (Wu & Wu 2025): the cylinder position that should give force F_r.

Two secant predictions from the measured (force, position) pairs: from the contact start
(0, X0) through the newest pair, and through the newest two pairs; blended by k1. The window
shifts every cycle, but the older pair is only replaced once the cylinder has moved by
`min_dx_mm`, so sensor noise on two nearly equal samples cannot make the local slope explode.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class LiaParams:
    k1: float = 0.5  # weight of the secant from the contact start
    min_dx_mm: float = 0.02  # the older pair moves on once the cylinder moved this far
    min_df_n: float = 0.05  # a local secant needs at least this force difference
    max_step_mm: float = 0.15  # trust region: 1 mm of stroke is ~10 mm at the fingertip


class LinearIterativeApproximator:
    def __init__(self, params: LiaParams | None = None) -> None:
        self.p = params or LiaParams()
        self.x0 = 0.0
        self.older: tuple[float, float] | None = None  # (F1, X1)
        self.newest: tuple[float, float] | None = None  # (F2, X2)

    def reset(self, x0_mm: float) -> None:
        """Contact started at cylinder position x0 (force 0 there)."""
        self.x0 = x0_mm
        self.older = None
        self.newest = None

    def observe(self, force_n: float, x_mm: float) -> None:
        if self.newest is not None and abs(x_mm - self.newest[1]) >= self.p.min_dx_mm:
            self.older = self.newest
        self.newest = (force_n, x_mm)

    def predict(self, target_n: float) -> float:
        """X_d = k1·X_d1 + (1 − k1)·X_d2, limited to ±max_step around the newest position."""
        if self.newest is None:
            return self.x0
        f2, x2 = self.newest
        p = self.p
        if f2 <= p.min_df_n:  # not pressing yet: no slope to go by, close in at the trust limit
            return x2 + p.max_step_mm if target_n > f2 else x2
        xd1 = (x2 - self.x0) / f2 * target_n + self.x0
        xd = xd1
        if self.older is not None:
            f1, x1 = self.older
            if abs(f2 - f1) >= p.min_df_n and (x2 - x1) / (f2 - f1) > 0:
                xd2 = (x2 - x1) / (f2 - f1) * (target_n - f2) + x2
                xd = p.k1 * xd1 + (1 - p.k1) * xd2
        return min(max(xd, x2 - p.max_step_mm), x2 + p.max_step_mm)
