"""`myolink bench robot`: simulation step + control time per 1 kHz tick (this machine, no bus).

The robot steps the synthetic operator's reach–grasp–lift scenario, targets at 100 Hz as the arm
tracker sends them, so the figure includes the contacts of a real grasp (a hand in free air
steps about twice as fast). The mujoco share is reported apart from our own control code.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from common.stats import summary


def bench_robot(n: int = 0, target_noise_deg: float = 0.0, seed: int = 0) -> dict:
    """`n` > 0 stops after n ticks (a quick check); 0 steps the scenario to the end of its release.

    `target_noise_deg` adds white noise to each 100 Hz joint target (and 10× that, in per cent,
    to the grasp force), to see how the grasp stands a noisy tracker: the result then also
    holds each phase's peak grasp force (the fingertips' contact forces summed) and whether the cylinder was lifted."""
    from common.world.scenario import Script, load_scenario
    from services.robot.sim import RobotSim

    sim = RobotSim()
    scenario = load_scenario("reach_grasp_lift")
    script = Script(scenario, loop=False)
    names = [p.name for p in scenario.phases]
    end_s = script.starts[names.index("release") + 1]
    ticks = round(end_s / sim.dt) if n <= 0 else min(n, round(end_s / sim.dt))
    step_us = np.zeros(ticks)
    physics_us = np.zeros(ticks)
    phase = np.zeros(ticks, int)
    rng = np.random.default_rng(seed)
    noise_rad = np.deg2rad(target_noise_deg)
    peak_n = np.zeros(len(names))
    z0 = float(sim.object_pos("cylinder")[2])
    lifted_m = 0.0
    for k in tqdm(range(ticks), desc="robot bench", unit="tick", mininterval=1.0, leave=False):
        state = script.evaluate(np.array([k * sim.dt]))
        i = int(state.phase_index[0])
        t0 = time.perf_counter_ns()
        if k % 10 == 0:  # the arm tracker's 100 Hz targets
            sim.reference.update(state.q[0] + noise_rad * rng.standard_normal(7), sim.time)
        force = float(state.force_n[0])
        if force > 0 and noise_rad:
            force = max(force * (1 + 10 * noise_rad * rng.standard_normal()), 0.0)
        sim.step(scenario.phases[i].gesture, force)
        step_us[k] = (time.perf_counter_ns() - t0) / 1e3
        physics_us[k] = sim.physics_ns / 1e3
        if k % 10 == 0:  # outside the timed part
            peak_n[i] = max(peak_n[i], sum(sim.fingertip_forces().values()))
            lifted_m = max(lifted_m, float(sim.object_pos("cylinder")[2]) - z0)
        phase[k] = i
    total = summary(step_us, "us")
    total["real_time_factor_p50"] = round(1000.0 / total["p50_us"], 2)
    per_phase = {
        names[i]: {"ticks": int((phase == i).sum()), "p50_us": round(float(np.median(step_us[phase == i])), 1),
                   "p99_us": round(float(np.percentile(step_us[phase == i], 99)), 1)}
        for i in np.unique(phase)
    }  # fmt: skip
    return {
        "step_plus_control": total,
        "mujoco_step": summary(physics_us, "us"),
        "control_p50_us": round(float(np.median(step_us - physics_us)), 1),
        "per_phase": per_phase,
        "timestep_ms": sim.dt * 1e3,
        "grasp": {
            "target_noise_deg": target_noise_deg,
            "seed": seed,
            "lifted_m": round(lifted_m, 4),
            "crush_guard_trips": sim.crush_guard.trips,
            "peak_grasp_force_n": {names[i]: round(float(peak_n[i]), 2) for i in np.unique(phase)},
        },
    }
