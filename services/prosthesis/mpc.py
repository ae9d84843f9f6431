"""Model predictive control of one cylinder towards the LIA's position (docs/algorithms.md), as a QP.

Model x(k+1) = a·x(k) + (1 − a)·u(k); decisions u(0..Nc−1), held after Nc; cost over Np steps
Q(x − x_d)² + R u² + R_d Δu² + w0·max(x − x_d, 0) (the overshoot term is a slack variable, so
the problem stays a QP); constraints: u within the stroke and every predicted step within the
cylinder's rated speed. The matrix is fixed, each solve only updates vectors and starts from the
last one. Two solvers (`MPC_SOLVERS`): "exact", DAQP's dual active-set method, which ends on the
QP's exact optimum in a handful of steps (~30 µs a solve here, most of it the Python around
DAQP); "osqp", the ADMM solver used until
2026-12-22 (~250 iterations, ~0.3 ms, u within ~5e-4 mm of the optimum), kept so that the figures
measured with it stay reproducible.
"""

from __future__ import annotations

import collections
import math
import time
from dataclasses import dataclass

import daqp
import numpy as np
import osqp
import scipy.sparse as sp

NO_BOUND = 1e30  # both solvers' infinity (OSQP_INFTY, DAQP_INF): bounds beyond it are no bounds
MPC_SOLVERS = ("exact", "osqp")
# DAQP needs a positive definite Hessian; the slacks have none. This curvature adds
# 1e-8·max(x − x_d, 0)² per step to a cost whose overshoot weight is 0.05 per mm: u moves by
# ~1e-9 mm, far below the encoder's 0.01 mm (and OSQP's 5e-4 mm)
SLACK_CURVATURE = 1e-8
DAQP_OPTIMAL = 1  # daqp's exitflag for a solved QP (soft constraints are not used here)


@dataclass(frozen=True)
class MpcParams:
    horizon: int = 10  # N_p
    control_horizon: int = 3  # N_c
    q: float = 1.0
    r: float = 1e-4
    r_delta: float = 0.3  # tuned by a sweep (0.3, 1, 3 × k1 0.2, 0.5 × w0 0.05, 0.5): lowest RMSE overall
    overshoot_w0: float = 0.05
    solver: str = "exact"  # one of MPC_SOLVERS


class _OsqpSolver:
    """OSQP, warm-started, at the tolerances every figure before 2026-12-22 was measured with."""

    def __init__(self, hessian: np.ndarray, a_matrix: np.ndarray, q: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray) -> None:  # fmt: skip
        n_c, n = hessian.shape[0], a_matrix.shape[1]
        big_p = sp.block_diag([2 * hessian, sp.csc_matrix((n - n_c, n - n_c))], format="csc")
        self._solver = osqp.OSQP()
        self._solver.setup(big_p, q, sp.csc_matrix(a_matrix), lo, hi, verbose=False, warm_starting=True,
                           polishing=False, eps_abs=1e-5, eps_rel=1e-5, max_iter=4000)  # fmt: skip
        # osqp.OSQP's update() and solve() wrap each call in checks and a results namespace
        # that cost more than the solve itself here: the compiled solver is called directly
        # (osqp is pinned; the MPC tests exercise this path)
        self._core = self._solver._solver

    def solve(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """The QP's solution, or None where OSQP did not solve it."""
        self._core.update_data_vec(q=q, l=lo, u=hi)
        self._core.solve()
        if self._core.info.status_val not in (1, 2):  # solved, solved inaccurate
            return None
        return self._core.solution.x


class _ExactSolver:
    """DAQP (dual active-set): the exact optimum of the QP, warm-started from the last active set."""

    def __init__(self, hessian: np.ndarray, a_matrix: np.ndarray, q: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray) -> None:  # fmt: skip
        n_c, n = hessian.shape[0], a_matrix.shape[1]
        big_h = np.zeros((n, n))
        big_h[:n_c, :n_c] = 2 * hessian
        big_h[n_c:, n_c:] = 2 * SLACK_CURVATURE * np.eye(n - n_c)
        self._model = daqp.Model()
        self._cold = np.zeros(a_matrix.shape[0], dtype=np.int32)  # no constraint assumed active
        flag, _ = self._model.setup(big_h, q, np.ascontiguousarray(a_matrix), hi, lo, self._cold)
        if flag < 0:
            raise RuntimeError(f"daqp could not set up the MPC's QP (exitflag {flag})")
        self._model.settings = {"eps_prox": 0.0}  # the Hessian is positive definite: no proximal steps
        self._restart = False

    def solve(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
        """The QP's optimum, or None where DAQP found none (its active set is then dropped)."""
        if self._restart:  # the last solve failed: its active set is no start
            self._model.update(f=q, bupper=hi, blower=lo, sense=self._cold)
        else:
            self._model.update(f=q, bupper=hi, blower=lo)
        z, _, flag, _ = self._model.solve()
        self._restart = flag != DAQP_OPTIMAL or not math.isfinite(float(z[0]))
        return None if self._restart else z


class CylinderMpc:
    def __init__(
        self, a: float, stroke_mm: float, max_step_mm: float, params: MpcParams | None = None
    ) -> None:
        self.p = p = params or MpcParams()
        if p.solver not in MPC_SOLVERS:
            raise ValueError(f"unknown MPC solver {p.solver!r}; expected one of {MPC_SOLVERS}")
        self.a, self.stroke, self.max_step = a, stroke_mm, max_step_mm
        n_p, n_c = p.horizon, p.control_horizon
        # x(k) = a^k x0 + sum_j a^(k-1-j) (1-a) u(min(j, Nc-1)),  k = 1..Np
        self.phi = a ** np.arange(1, n_p + 1)
        gamma = np.zeros((n_p, n_c))
        for k in range(1, n_p + 1):
            for j in range(k):
                gamma[k - 1, min(j, n_c - 1)] += a ** (k - 1 - j) * (1 - a)
        self.gamma = gamma
        diff = np.eye(n_c) - np.eye(n_c, k=-1)  # Δu; Δu(0) = u(0) − u_prev
        self.hessian = p.q * gamma.T @ gamma + p.r * np.eye(n_c) + p.r_delta * diff.T @ diff
        self._diff = diff
        # speed: (1-a)(u(k) - x(k)) within ±max_step for k < Nc, with x(0) = x0
        prev_state = np.vstack([np.zeros((1, n_c)), gamma[: n_c - 1]])
        speed = (1 - a) * (np.eye(n_c) - prev_state)
        self._speed_phi = np.concatenate([[1.0], self.phi[: n_c - 1]]) * (1 - a)
        rows = [
            np.hstack([np.eye(n_c), np.zeros((n_c, n_p))]),  # stroke
            np.hstack([-gamma, np.eye(n_p)]),  # s − x ≥ −x_d  (s ≥ x − x_d)
            np.hstack([np.zeros((n_p, n_c)), np.eye(n_p)]),  # s ≥ 0
            np.hstack([speed, np.zeros((n_c, n_p))]),
        ]
        self.a_matrix = np.vstack(rows)
        self._q = np.concatenate([np.zeros(n_c), np.full(n_p, p.overshoot_w0)])
        self._lo = np.zeros(2 * n_c + 2 * n_p)
        self._hi = np.concatenate([np.full(n_c, stroke_mm), np.full(2 * n_p, NO_BOUND), np.zeros(n_c)])
        self._q_free = 2 * p.q * gamma.T  # q_u = this @ free − 2·R_d·u_prev·(Δ's first column)
        self._q_prev = 2 * p.r_delta * diff.T[:, 0]
        solver_type = _ExactSolver if p.solver == "exact" else _OsqpSolver
        self._solver = solver_type(self.hessian, self.a_matrix, *self._vectors(0.0, 0.0, 0.0))
        self.solve_times_s: collections.deque[float] = collections.deque(
            maxlen=200_000
        )  # bounded: a service runs for days
        # and the solve's CPU time: on a shared machine the wall time includes every preemption
        self.cpu_times_s: collections.deque[float] = collections.deque(maxlen=200_000)
        self.last_solve_s = 0.0
        self.last_solution: np.ndarray | None = None  # the last solve's u(0..Nc−1) and slacks
        self.failures = 0  # solves that found no solution (solve() fell back to a move at the rated speed)

    def qp(self, x0: float, x_d: float, u_prev: float) -> tuple[np.ndarray, ...]:
        """One step's QP as P, q, A, l, u (minimise ½zᵀPz + qᵀz subject to l ≤ Az ≤ u, with z
        = u(0..Nc−1) then the slacks), copied: to check a solver against another."""
        n = self.a_matrix.shape[1]
        big_p = np.zeros((n, n))
        big_p[: self.p.control_horizon, : self.p.control_horizon] = 2 * self.hessian
        q, lo, hi = self._vectors(x0, min(max(x_d, 0.0), self.stroke), u_prev)
        return big_p, q.copy(), self.a_matrix.copy(), lo.copy(), hi.copy()

    def _vectors(self, x0: float, x_d: float, u_prev: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The QP's linear cost and bounds for this step: the constant parts are kept, only the
        slices that depend on (x0, x_d, u_prev) are written (100 Hz × five fingers)."""
        n_p, n_c = self.p.horizon, self.p.control_horizon
        free = self.phi * x0 - x_d  # predicted error with u = 0
        self._q[:n_c] = self._q_free @ free - u_prev * self._q_prev
        speed_mid = self._speed_phi * x0
        self._lo[n_c : n_c + n_p] = free
        self._lo[-n_c:] = speed_mid - self.max_step
        self._hi[-n_c:] = speed_mid + self.max_step
        return self._q, self._lo, self._hi

    def solve(self, x0: float, x_d: float, u_prev: float) -> float:
        """The first input of the optimal sequence (mm)."""
        start, cpu_start = time.perf_counter(), time.thread_time()
        x_d = min(max(x_d, 0.0), self.stroke)
        z = self._solver.solve(*self._vectors(x0, x_d, u_prev))
        self.last_solve_s = time.perf_counter() - start
        self.solve_times_s.append(self.last_solve_s)
        self.cpu_times_s.append(time.thread_time() - cpu_start)
        self.last_solution = z
        if z is None:  # no solution (counted): head for x_d at the rated speed
            self.failures += 1
            u = x0 + np.clip(x_d - x0, -self.max_step, self.max_step) / (1 - self.a)
        else:
            u = float(z[0])
        # OSQP's tolerance may leave u a hair outside its box: the box is a hard limit
        lo_u = max(0.0, x0 - self.max_step / (1 - self.a))
        hi_u = min(self.stroke, x0 + self.max_step / (1 - self.a))
        return float(min(max(u, lo_u), hi_u))
