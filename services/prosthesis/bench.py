"""`myolink bench prosthesis`: the service's CPU per 10 ms step, per part, on a seeded script.

The real service (`ProsthesisService.step`) on the in-process fake bus, fed a fixed intent
script: `idle` (no intent: the open hand at rest, what the service costs while nobody grasps) and
`grasp` (a power grasp whose force follows eval prosthesis's varying target). Each part is timed
in CPU time (`time.process_time`) around the service's own calls: the controller (LIA + MPC per
finger), the plant (the simulated bench hand) and the state message (its fields and encoding, as
the fake bus encodes what it is given); `step` is the whole tick. The figures are CPU µs per step
(10 ms of hand time); the live service adds the zenoh send and the loop's wake-ups.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from common import streams
from common.messages import HandIntent
from common.testing import FakeBus
from services.prosthesis.config import ProsthesisConfig
from services.prosthesis.evaluate import target_profile
from services.prosthesis.objects import OBJECTS
from services.prosthesis.service import ProsthesisService

SCENARIOS = ("idle", "grasp")
PARTS = ("controller", "plant", "message")


def _timed(fn: Callable[..., Any], spent: dict[str, float], part: str) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[part] += time.process_time() - start

    return wrapper


def bench_scenario(
    scenario: str, seconds: float = 10.0, seed: int = 0, mpc_solver: str = "exact"
) -> dict[str, float]:
    """CPU µs per step of each part of the service for one scripted scenario."""
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    config = ProsthesisConfig(seed=seed, mpc_solver=mpc_solver)
    svc = ProsthesisService(config, FakeBus(service="prosthesis"))
    svc.start()
    spent = dict.fromkeys(("step", *PARTS), 0.0)
    svc.controller.step = _timed(svc.controller.step, spent, "controller")
    svc.hand.step = _timed(svc.hand.step, spent, "plant")
    svc._publish = _timed(svc._publish, spent, "message")
    n = round(seconds * config.rate_hz)
    dt = 1.0 / config.rate_hz
    forces = target_profile(OBJECTS[config.object], "varying", np.arange(n) * dt) * 5  # a power grasp's total
    clock = svc.bus.clock
    try:
        for k in range(n):
            now = clock.advance(dt)
            if scenario == "grasp":
                svc.bus.inject(streams.HAND_INTENT, HandIntent(gesture="power", force_n=float(forces[k])))
            start = time.process_time()
            svc.step(now)
            spent["step"] += time.process_time() - start
            svc.bus.sent.clear()  # a long run must not keep every message
    finally:
        svc.stop()
    out = {part: round(s / n * 1e6, 1) for part, s in spent.items()}
    out["steps"] = n
    solves = np.array(svc.controller.solve_times_s(cpu=True)) * 1e6
    out["mpc_solves"] = len(solves)
    if len(solves):  # each solve's own CPU time (thread time around it, inside "controller")
        out["mpc_solve_cpu_us"] = {"mean": round(float(solves.mean()), 1), "p50": round(float(np.median(solves)), 1),
                                   "p99": round(float(np.percentile(solves, 99)), 1)}  # fmt: skip
        out["mpc_solves_per_cpu_s"] = round(1e6 / float(solves.mean()))
    return out


def run_prosthesis_bench(seconds: float = 10.0, seed: int = 0, mpc_solver: str = "exact") -> dict:
    """Both scenarios; µs per step and the share of one core at the service's 100 Hz."""
    result: dict = {
        "seconds": seconds,
        "seed": seed,
        "mpc_solver": mpc_solver,
        "unit": "CPU µs per 10 ms step",
    }
    for scenario in SCENARIOS:
        r = bench_scenario(scenario, seconds, seed, mpc_solver)
        r["core_pct_at_100_hz"] = round(r["step"] / 1e4 * 100, 2)
        result[scenario] = r
    return result
