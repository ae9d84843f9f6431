"""`myolink bench robot`: simulation + control time per 1 ms of simulated time (this machine, no bus).

The robot steps the synthetic operator's reach–grasp–lift scenario, targets at 100 Hz as the arm
tracker sends them, so the figure includes the contacts of a real grasp (a hand in free air
steps about twice as fast). It wakes as the service does, every `steps_per_wake` physics steps;
each wake-up's time is divided by its steps, so figures with different wake-up sizes compare
(`--steps-per-wake 1` is the 1 kHz Python loop). The mujoco share is reported apart from our
own control code.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from common.stats import summary


def bench_robot(
    n: int = 0, target_noise_deg: float = 0.0, seed: int = 0, steps_per_wake: int | None = None
) -> dict:
    """`n` > 0 stops after n ticks (a quick check); 0 steps the scenario to the end of its release.

    `target_noise_deg` adds white noise to each 100 Hz joint target (and 10× that, in per cent,
    to the grasp force), to see how the grasp stands a noisy tracker: the result then also
    holds each phase's peak grasp force (the fingertips' contact forces summed) and whether the cylinder was lifted."""
    from common.world.scenario import Script, load_scenario
    from services.robot.config import RobotConfig
    from services.robot.sim import RobotSim

    nstep = steps_per_wake or RobotConfig().steps_per_wake

    sim = RobotSim()
    scenario = load_scenario("reach_grasp_lift")
    script = Script(scenario, loop=False)
    names = [p.name for p in scenario.phases]
    end_s = script.starts[names.index("release") + 1]
    ticks = round(end_s / sim.dt) if n <= 0 else min(n, round(end_s / sim.dt))
    wakes = ticks // nstep
    step_us = np.zeros(wakes)  # per wake-up, divided by its steps
    physics_us = np.zeros(wakes)
    phase = np.zeros(wakes, int)
    rng = np.random.default_rng(seed)
    noise_rad = np.deg2rad(target_noise_deg)
    peak_n = np.zeros(len(names))
    z0 = float(sim.object_pos("cylinder")[2])
    lifted_m = 0.0
    for w in tqdm(range(wakes), desc="robot bench", unit="wake", mininterval=1.0, leave=False):
        k = w * nstep
        state = script.evaluate(np.array([k * sim.dt]))
        i = int(state.phase_index[0])
        t0 = time.perf_counter_ns()
        if k % 10 < nstep:  # the arm tracker's 100 Hz targets
            sim.reference.update(state.q[0] + noise_rad * rng.standard_normal(7), sim.time)
        force = float(state.force_n[0])
        if force > 0 and noise_rad:
            force = max(force * (1 + 10 * noise_rad * rng.standard_normal()), 0.0)
        sim.step(scenario.phases[i].gesture, force, nstep=nstep)
        step_us[w] = (time.perf_counter_ns() - t0) / 1e3 / nstep
        physics_us[w] = sim.physics_ns / 1e3 / nstep
        if k % 10 < nstep:  # outside the timed part
            peak_n[i] = max(peak_n[i], sum(sim.fingertip_forces().values()))
            lifted_m = max(lifted_m, float(sim.object_pos("cylinder")[2]) - z0)
        phase[w] = i
    total = summary(step_us, "us")
    total["real_time_factor_p50"] = round(1000.0 / total["p50_us"], 2)
    per_phase = {
        names[i]: {"ticks": int((phase == i).sum()) * nstep, "p50_us": round(float(np.median(step_us[phase == i])), 1),
                   "p99_us": round(float(np.percentile(step_us[phase == i], 99)), 1)}
        for i in np.unique(phase)
    }  # fmt: skip
    return {
        "step_plus_control": total,
        "mujoco_step": summary(physics_us, "us"),
        "control_p50_us": round(float(np.median(step_us - physics_us)), 1),
        "per_phase": per_phase,
        "timestep_ms": sim.dt * 1e3,
        "steps_per_wake": nstep,
        "note": "per 1 ms of simulated time: each wake-up's time divided by its physics steps",
        "grasp": {
            "target_noise_deg": target_noise_deg,
            "seed": seed,
            "lifted_m": round(lifted_m, 4),
            "crush_guard_trips": sim.crush_guard.trips,
            "peak_grasp_force_n": {names[i]: round(float(peak_n[i]), 2) for i in np.unique(phase)},
        },
    }


def replay_trace(recording: str, out: str | None = None, until_s: float = 0.0) -> dict:
    """The robot service, in process on the fake bus, fed a recording's joint targets and hand
    intents at the times the recorder received them, 1 ms a step, as fast as it steps. With
    `out`, while the hand grasps, each step's contact normal forces go there (CSV), per finger
    and per link (p, m, d, tip), with the desired force and the touch sensors' sum. How the
    grasp-force spikes were found (docs/results.md, "Robot"): the live run's commands, replayed,
    step by step. The service wakes every `steps_per_wake` steps, as live; `until_s` > 0 stops
    that far into the recording. The result holds each cycle's outcome and force figures, from
    the replayed robot states against the recording's hand truth (report.py, `cycle_outcomes`),
    with the cycle's peak over every wake-up (`step_peak_n`, the states sample at 100 Hz)."""
    import mujoco

    from common import keys, streams
    from common.mcap_io import McapReader
    from common.testing import FakeBus, FakeClock
    from services.robot.config import RobotConfig
    from services.robot.mjcf import FINGERS
    from services.robot.report import cycle_outcomes, cycle_starts
    from services.robot.service import RobotService

    wanted = {streams.JOINT_TARGET.name: streams.JOINT_TARGET, streams.HAND_INTENT.name: streams.HAND_INTENT}
    msgs = []
    truth = []  # the operator's hand: (received, source time, force, phase)
    for m in McapReader(recording).messages():
        _, name = keys.stream_of(m.key)
        if name in wanted:
            msgs.append((m.log_time_ns, wanted[name], m.decode()))
        elif name == streams.TRUTH_HAND.name:
            hand = m.decode()
            for h in hand.samples():  # each at when it would have arrived on its own
                received = m.log_time_ns - (hand.header.stamp_ns - h.header.stamp_ns)
                truth.append((received, h.header.stamp_ns, h.force_n, h.phase))
    if not msgs:
        raise SystemExit(f"{recording}: no joint targets or hand intents to replay")
    msgs.sort(key=lambda x: x[0])
    if until_s > 0:
        msgs = [m for m in msgs if m[0] - msgs[0][0] <= until_s * 1e9]
    truth = [h for h in truth if h[0] <= msgs[-1][0]]  # the replayed span's cycles only
    truth_t = [h[1] for h in truth]
    truth_f = [h[2] for h in truth]
    truth_phase = [h[3] for h in truth]
    # source time → the recorder's (the replay's clock): what the truth took to reach the recorder
    to_log_ns = float(np.median([h[0] - h[1] for h in truth])) if truth else 0.0
    clock = FakeClock(start_ns=msgs[0][0] - 10_000_000)
    t0_ns = clock()
    config = RobotConfig()
    wake_s = config.steps_per_wake * 1e-3
    svc = RobotService(config, FakeBus(service="robot", clock=clock))
    svc.start()
    sim, model, data = svc.sim, svc.sim.model, svc.sim.data
    links = [f"{f}_{k}" for f in FINGERS for k in ("p", "m", "d", "tip")]
    link_of = {}  # geom → column: the tip sphere, else its body's link
    for g in range(model.ngeom):
        body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) or ""
        if g in sim.tip_geom:
            link_of[g] = links.index(f"{sim.tip_geom[g]}_tip")
        elif body in links:
            link_of[g] = links.index(body)
    force6 = np.zeros(6)
    rows = []
    k = 0
    for step in tqdm(
        range(int((msgs[-1][0] - clock()) / 1e9 / wake_s)),
        desc="replay",
        unit="wake",
        mininterval=1.0,
        leave=False,
    ):
        now = clock.advance(wake_s)
        while k < len(msgs) and msgs[k][0] <= now:
            svc.bus.inject(msgs[k][1], msgs[k][2])
            k += 1
        svc.step(now)
        if svc.force_cmd <= 0:
            continue
        per_link = np.zeros(len(links))
        for i in range(data.ncon if out else 0):
            c = data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            hand = g1 if g1 in link_of else g2 if g2 in link_of else None
            if hand is None or (g1 if hand == g2 else g2) not in sim.object_geom:
                continue
            mujoco.mj_contactForce(model, data, i, force6)
            per_link[link_of[hand]] += abs(force6[0])
        rows.append(
            [
                step * wake_s,
                svc.gesture == "power",
                svc.force_cmd,
                sum(sim.fingertip_forces().values()),
                *per_link,
            ]
        )
    svc.stop()  # the outbox sends what it holds
    table = np.array(rows).reshape(-1, 4 + len(links))
    if out:
        header = "t_s,power,desired_n,touch_sum_n," + ",".join(f"{name}_n" for name in links)
        np.savetxt(out, table, delimiter=",", header=header, comments="", fmt="%.4g")
    power = table[table[:, 1] == 1]
    peak = int(power[:, 3].argmax()) if len(power) else 0
    states = svc.bus.published(streams.ROBOT_STATE)
    # one clock for states and truth: each state's intent's source time (as the report pairs them)
    state_ns = np.array(
        [min((o.stamp_ns for o in s.header.origin), default=s.header.stamp_ns) for s in states]
    )
    phase_log = list(zip(truth_t, truth_phase, strict=True))
    cycles = (
        cycle_outcomes(states, state_ns, phase_log, (np.array(truth_t), np.array(truth_f), truth_phase))
        if states and phase_log
        else []
    )
    bounds = [*((t + to_log_ns - t0_ns) / 1e9 for t in cycle_starts(phase_log)), np.inf] if phase_log else []
    for row in cycles:
        c = row["cycle"]
        mine = power[(power[:, 0] >= bounds[c]) & (power[:, 0] < bounds[c + 1])]
        row["step_peak_n"] = round(float(mine[:, 3].max()), 2) if len(mine) else None
        row["step_peak_t_s"] = round(float(mine[int(mine[:, 3].argmax()), 0]), 3) if len(mine) else None
        row["peak_desired_n"] = round(float(mine[:, 2].max()), 2) if len(mine) else None
    return {
        "recording": str(recording), "trace": out, "steps_traced": len(table),
        "power_peak_n": float(power[peak, 3]) if len(power) else 0.0,
        "power_peak_t_s": float(power[peak, 0]) if len(power) else 0.0,
        "power_peak_desired_n": float(power[:, 2].max()) if len(power) else 0.0,
        "peak_link": links[int(power[peak, 4:].argmax())] if len(power) and out else "",
        "cycles": cycles,
        "note": "t_s from the replay's start; per cycle: peak_ratio and hold_rmse_pct over the replayed "
        "robot states (100 Hz), step_peak_n over every wake-up of the power grasp",
    }  # fmt: skip
