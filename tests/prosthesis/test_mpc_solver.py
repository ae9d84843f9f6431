"""The MPC's exact QP solve: KKT conditions and a tight reference solver on random QPs of its
shape, failed solves, and the setting that keeps OSQP."""

from __future__ import annotations

import math

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from scipy.optimize import nnls

from common import streams
from common.errors import UserError
from common.messages import HandIntent
from common.testing import FakeBus, run_steps
from services.prosthesis.config import ProsthesisConfig
from services.prosthesis.cylinder import CONTROL_DT_S, CylinderSpec
from services.prosthesis.mpc import CylinderMpc, MpcParams
from services.prosthesis.service import ProsthesisService

ACTIVE_TOL = 1e-7  # a row this close to a bound is taken as active


def random_mpcs(seed: int, count: int):
    """MPCs of the service's shape (N_p 10, N_c 3) with random cylinders, weights and limits."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        spec = CylinderSpec(
            stroke_mm=rng.uniform(8, 20), tau_s=rng.uniform(0.01, 0.1), speed_mm_s=rng.uniform(5, 50)
        )
        params = MpcParams(q=rng.uniform(0.5, 2), r=10 ** rng.uniform(-5, -2), r_delta=10 ** rng.uniform(-1.5, 0.5),
                           overshoot_w0=rng.uniform(0, 0.5))  # fmt: skip
        yield CylinderMpc(spec.a(CONTROL_DT_S), spec.stroke_mm, spec.speed_mm_s * CONTROL_DT_S, params), rng


def random_states(mpc: CylinderMpc, rng: np.random.Generator, count: int):
    """(x0, x_d, u_prev) as a closed loop sees them: mostly near each other, some far (targets
    past the stroke, big jumps), in a sequence so that every solve starts from the last one."""
    x = rng.uniform(0, mpc.stroke)
    for _ in range(count):
        x = float(np.clip(x + rng.normal(0, 0.5), 0, mpc.stroke))
        spread = rng.choice([0.05, 0.5, 5.0])
        yield x, x + rng.normal(0, spread), float(np.clip(x + rng.normal(0, spread), 0, mpc.stroke))


def kkt_residual(p: np.ndarray, q: np.ndarray, a: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 z: np.ndarray) -> tuple[float, float]:  # fmt: skip
    """Worst bound violation, and the least stationarity residual ‖Pz + q + Aᵀy‖ over multipliers
    y that only active rows carry, with the sign their side allows (so complementarity and dual
    feasibility hold by construction): the optimality certificate of a convex QP."""
    az = a @ z
    violation = float(max(np.max(lo - az), np.max(az - hi), 0.0))
    upper, lower = np.abs(az - hi) <= ACTIVE_TOL, np.abs(az - lo) <= ACTIVE_TOL
    columns = np.hstack([a[upper].T, -a[lower].T])  # y ≥ 0 pushes an upper row down, a lower up
    gradient = p @ z + q
    if columns.shape[1] == 0:
        return violation, float(np.linalg.norm(gradient))
    _, residual = nnls(columns, -gradient)
    return violation, float(residual)


def reference_u0(p, q, a, lo, hi) -> float:
    """OSQP far tighter than the service ever ran it, polished: a reference, not the solver."""
    solver = osqp.OSQP()
    solver.setup(sp.csc_matrix(p), q, sp.csc_matrix(a), lo, hi, verbose=False, eps_abs=1e-11,
                 eps_rel=1e-11, max_iter=500_000, polishing=True)  # fmt: skip
    result = solver.solve(raise_error=False)
    assert result.info.status_val == 1, result.info.status
    return float(result.x[0])


def test_the_exact_solve_meets_the_kkt_conditions_and_matches_a_tight_reference_on_random_qps():
    worst_stationarity = worst_violation = worst_u0 = 0.0
    solves = 0
    for mpc, rng in random_mpcs(seed=21, count=12):
        for x0, x_d, u_prev in random_states(mpc, rng, count=60):
            mpc.solve(x0, x_d, u_prev)
            assert mpc.failures == 0, "every QP here is feasible (u = x0 keeps every constraint)"
            qp = mpc.qp(x0, x_d, u_prev)
            violation, stationarity = kkt_residual(*qp, mpc.last_solution)
            scale = 1.0 + float(np.linalg.norm(qp[1]))
            worst_violation = max(worst_violation, violation)
            worst_stationarity = max(worst_stationarity, stationarity / scale)
            worst_u0 = max(worst_u0, abs(mpc.last_solution[0] - reference_u0(*qp)))
            solves += 1
    assert solves == 720
    assert worst_violation <= 1e-9
    # the slacks' 1e-8 curvature (mpc.SLACK_CURVATURE) is the only departure from the QP
    assert worst_stationarity <= 1e-7
    assert worst_u0 <= 1e-6, "OSQP's own default tolerance leaves u ~5e-4 mm off: this is 500× tighter"


def test_an_infeasible_qp_is_counted_falls_back_inside_the_stroke_and_the_next_solve_is_exact():
    spec = CylinderSpec()
    a, max_step = spec.a(), spec.speed_mm_s * CONTROL_DT_S
    mpc = CylinderMpc(a, spec.stroke_mm, max_step)
    mpc.solve(8.0, 8.5, 8.0)
    # a cylinder read past its stroke: the speed limit keeps u(0) above 19 mm, the stroke below 16
    u = mpc.solve(20.0, 12.0, 20.0)
    assert mpc.failures == 1 and mpc.last_solution is None
    assert math.isfinite(u) and 0.0 <= u <= spec.stroke_mm
    again = mpc.solve(8.0, 8.5, 8.0)
    fresh = CylinderMpc(a, spec.stroke_mm, max_step).solve(8.0, 8.5, 8.0)
    assert mpc.failures == 1
    assert again == pytest.approx(fresh, abs=1e-9), "the failed solve's active set is not reused"


def test_osqp_stays_available_behind_the_setting_and_an_unknown_solver_is_refused():
    spec = CylinderSpec()
    a, max_step = spec.a(), spec.speed_mm_s * CONTROL_DT_S
    exact = CylinderMpc(a, spec.stroke_mm, max_step, MpcParams(solver="exact")).solve(5.0, 5.3, 5.0)
    admm = CylinderMpc(a, spec.stroke_mm, max_step, MpcParams(solver="osqp")).solve(5.0, 5.3, 5.0)
    assert admm == pytest.approx(exact, abs=1e-3)  # OSQP at its 1e-5 tolerances
    with pytest.raises(ValueError, match="unknown MPC solver"):
        CylinderMpc(a, spec.stroke_mm, max_step, MpcParams(solver="cvx"))
    with pytest.raises(UserError, match="mpc_solver"):
        ProsthesisService(ProsthesisConfig(mpc_solver="cvx"), FakeBus(service="prosthesis")).start()


class _NeverSolves:
    """A solver that finds no solution: what the service does when a real one fails."""

    def solve(self, q, lo, hi):
        return None


def test_the_service_counts_failed_solves_in_its_health_and_keeps_commands_inside_the_stroke():
    svc = ProsthesisService(ProsthesisConfig(), FakeBus(service="prosthesis"))
    svc.start()
    try:
        for _ in range(150):  # approach and grip
            svc.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=8.0))
            run_steps(svc, 0.01)
        assert svc.bus.counters.get("mpc_failures") == 0
        for f in svc.controller.fingers:
            f.mpc._solver = _NeverSolves()
        for _ in range(50):
            svc.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=8.0))
            run_steps(svc, 0.01)
        failed = svc.bus.counters.get("mpc_failures")
        assert failed > 0 and failed == svc.controller.mpc_failures()
        last = svc.bus.published(streams.PROSTHESIS_STATE)[-50:]
        strokes = [f.cyl.stroke_mm for f in svc.controller.fingers]
        assert all(np.isfinite(s.command_mm).all() for s in last)
        assert all(0.0 <= u <= st for s in last for u, st in zip(s.command_mm, strokes, strict=True))
    finally:
        svc.stop()
