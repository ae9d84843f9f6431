"""`myolink bench robot`: simulation step + control time per 1 kHz tick (this machine, no bus)."""

from __future__ import annotations

import time

import numpy as np

from common.stats import summary


def bench_robot(n: int = 5000) -> dict:
    from services.robot.sim import RobotSim

    sim = RobotSim()
    times = []
    for k in range(n):
        if k % 10 == 0:  # a 100 Hz target stream
            sim.reference.update(sim.q + 0.002 * np.sin(k / 500), sim.time)
        t0 = time.perf_counter_ns()
        sim.step("power", 5.0)
        times.append((time.perf_counter_ns() - t0) / 1e3)
    s = summary(times, "us")
    s["real_time_factor_p50"] = round(1000.0 / s["p50_us"], 2)
    return {"step_plus_control": s, "timestep_ms": sim.dt * 1e3}
