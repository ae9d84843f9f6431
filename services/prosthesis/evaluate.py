"""`myolink eval prosthesis`: the paper's Table 1 on our simulated hand, and a Fig. 14-like plot.

Every object × {LIA+MPC, admittance, LIA+PID} × {constant, varying} target, seeded. Errors are
true contact force (proximal + middle + distal, from the simulator) minus target, pooled over the
five fingers of a power grasp, from `settle_s` after the start (so the approach is left out, as in
the paper's figures): RMSE, max |e|, mean e (signed, as the paper's negative means show) and SD of
e, in N; each cell over several seeded benches (mean and spread over trials).
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec
import numpy as np

from services.prosthesis.config import PlantConfig
from services.prosthesis.control import MODES, FingerParams
from services.prosthesis.hand_control import HandController
from services.prosthesis.objects import OBJECTS, SoftObject
from services.prosthesis.plant import ProstheticHand

TARGETS = ("constant", "varying")
COLUMNS = ("rmse", "max", "mean", "sd")  # N: Table 1's RMSE, max |e|, mean e (signed), SD of e
PAPER_TABLE_1 = {  # Wu & Wu 2025, Table 1: (RMSE, max error, mean error, SD) in N, constant / varying target
    "sponge": {
        "mpc": ((0.4209, 1.0489, 0.2150, 0.3147), (0.8068, 2.2061, 0.4337, 0.6955)),
        "admittance": ((0.9767, 1.6973, 0.5359, 0.7742), (1.7685, 3.6155, -0.9912, 0.6063)),
        "pid": ((0.5103, 1.0300, 0.2495, 0.4701), (1.7726, 4.3854, 0.2797, 1.5344)),
    },
    "cotton_doll": {
        "mpc": ((0.4500, 1.3273, 0.1816, 0.2494), (1.3537, 3.9274, 0.5565, 0.7517)),
        "admittance": ((0.8077, 2.4817, 0.6917, 0.5512), (1.5234, 2.5414, 1.0891, 0.7839)),
        "pid": ((0.9131, 1.5438, 0.3532, 0.8556), (1.6440, 4.5594, 0.7784, 1.2610)),
    },
    "silica_gel_column": {
        "mpc": ((1.0317, 2.0128, -0.2345, 0.6727), (1.2478, 2.2787, -0.6884, 1.0170)),
        "admittance": ((1.9314, 2.7228, 1.1697, 0.9033), (2.6348, 4.9876, 0.7574, 0.7078)),
        "pid": ((1.0837, 2.2783, 0.6289, 1.0410), (2.0797, 4.3806, 0.3062, 1.4421)),
    },
    "empty_bottle": {
        "mpc": ((1.3085, 3.8693, -0.0790, 0.7569), (1.1668, 3.3395, 0.6302, 1.0801)),
        "admittance": ((1.7759, 2.7886, 1.0125, 0.5789), (1.1655, 3.1328, 0.4134, 1.1949)),
        "pid": ((1.2319, 2.4915, 0.6946, 0.9461), (1.8022, 3.8478, 0.9297, 1.3424)),
    },
}
PAPER_RMSE_N = {o: {m: (c[0][0], c[1][0]) for m, c in modes.items()} for o, modes in PAPER_TABLE_1.items()}
BASELINES = ("admittance", "pid")
CALIBRATION_BAND = (0.5, 2.0)  # the baselines' RMSE within this ratio of the paper's, per cell


def target_profile(obj: SoftObject, kind: str, t: np.ndarray) -> np.ndarray:
    """Constant: the paper's 2 N (3 N for stiff objects). Varying: steps and a slow sine about it."""
    base = obj.constant_target_n
    if kind == "constant":
        return np.full_like(t, base)
    step = np.where((t % 8.0) < 4.0, 0.0, 0.5 * base)
    sine = 0.25 * base * np.sin(2 * np.pi * t / 3.0)
    return base + np.where(t < 3.0, 0.0, step + sine)


@dataclass
class Trial:
    t: np.ndarray
    target: np.ndarray  # (steps,)
    force: np.ndarray  # (steps, fingers) true
    measured: np.ndarray  # (steps, fingers)
    x: np.ndarray  # (steps, fingers)
    u: np.ndarray  # (steps, fingers)
    solve_s: list[float]  # wall time of each MPC solve
    solve_cpu_s: list[float]  # and its CPU time
    mpc_failures: int = 0  # MPC solves that found no solution


def run_trial(obj: SoftObject, mode: str, kind: str, seconds: float = 14.0, seed: int = 0,
              params: FingerParams | None = None, plant: PlantConfig | None = None,
              predictor: str = "full", mpc_solver: str = "exact") -> Trial:  # fmt: skip
    hand = ProstheticHand(obj, seed=seed, plant=plant)
    params = params or FingerParams.for_plant(hand.plant, predictor, mpc_solver)
    ctl = HandController(mode, limit_n=obj.limit_n, params=params)
    n = round(seconds / 0.01)
    t = np.arange(n) * 0.01
    target = target_profile(obj, kind, t)
    force, measured, xs, us = (np.zeros((n, hand.n_fingers)) for _ in range(4))
    readings = hand.read()
    for k in range(n):
        u = ctl.step(np.full(hand.n_fingers, target[k]), readings.x_mm, readings.pressure_n)
        readings = hand.step(u)
        force[k], measured[k] = hand.truth_force_n(), readings.pressure_n.sum(axis=1)
        xs[k], us[k] = readings.x_mm, u
    return Trial(t, target, force, measured, xs, us, ctl.solve_times_s(), ctl.solve_times_s(cpu=True),
                 ctl.mpc_failures())  # fmt: skip


def errors(trial: Trial, settle_s: float) -> dict[str, float]:
    """Table 1's columns for one trial: true force − target pooled over the grasp's fingers."""
    keep = trial.t >= settle_s
    e = (trial.force[keep] - trial.target[keep, None]).ravel()
    return {"rmse": float(np.sqrt(np.mean(e**2))), "max": float(np.max(np.abs(e))),
            "mean": float(np.mean(e)), "sd": float(np.std(e))}  # fmt: skip


def _cell(per_trial: list[dict[str, float]]) -> dict:
    """Mean and spread (SD over trials) of each column, and the trials themselves."""
    out: dict = {}
    for c in COLUMNS:
        v = np.array([t[c] for t in per_trial])
        out[c] = {"mean": float(v.mean()), "spread": float(v.std())}
    out["trials"] = len(per_trial)
    return out


def evaluate_prosthesis(seconds: float = 14.0, settle_s: float = 2.5, seed: int = 0, trials: int = 5,
                        objects: list[str] | None = None, modes: list[str] | None = None,
                        plant: PlantConfig | None = None, predictor: str = "full",
                        mpc_solver: str = "exact", progress: bool = True) -> tuple[dict, dict]:  # fmt: skip
    """Every object × mode × target over `trials` seeded benches (seeds seed, seed + 1, …): each
    seed draws its own stiffness, contact offsets, sensor gains and noise."""
    from tqdm import tqdm

    names = objects or list(OBJECTS)
    modes = modes or list(MODES)
    jobs = [(o, m, k, s) for o in names for m in modes for k in TARGETS for s in range(seed, seed + trials)]
    per_trial: dict = {}
    traces: dict = {}
    solve: list[float] = []
    solve_cpu: list[float] = []
    failures = 0
    for o, m, k, s in tqdm(jobs, desc="prosthesis trials", disable=not progress):
        trial = run_trial(
            OBJECTS[o], m, k, seconds, s, plant=plant, predictor=predictor, mpc_solver=mpc_solver
        )
        per_trial.setdefault((o, m, k), []).append(errors(trial, settle_s))
        if s == seed:
            traces[(o, m, k)] = trial
        if m == "mpc":
            solve += trial.solve_s
            solve_cpu += trial.solve_cpu_s
            failures += trial.mpc_failures
    table = {o: {m: {k: _cell(per_trial[(o, m, k)]) for k in TARGETS} for m in modes} for o in names}
    best = {o: {k: min(modes, key=lambda m, o=o, k=k: table[o][m][k]["rmse"]["mean"]) for k in TARGETS}
            for o in names}  # fmt: skip
    paper = {o: {m: {k: dict(zip(COLUMNS, PAPER_TABLE_1[o][m][i], strict=True)) for i, k in enumerate(TARGETS)}
                 for m in modes} for o in names}  # fmt: skip
    ratios = {o: {m: {k: round(table[o][m][k]["rmse"]["mean"] / paper[o][m][k]["rmse"], 2) for k in TARGETS}
                  for m in modes} for o in names}  # fmt: skip
    lo, hi = CALIBRATION_BAND
    in_band = [lo <= ratios[o][m][k] <= hi for o in names for m in modes if m in BASELINES for k in TARGETS]
    result = {
        "seed": seed, "trials": trials, "seconds": seconds, "settle_s": settle_s, "mpc_predictor": predictor,
        "mpc_solver": mpc_solver, "plant": msgspec.to_builtins(plant or PlantConfig()),
        "table": table, "paper_table_1": paper, "rmse_ratio_to_paper": ratios,
        "baselines_in_band": {"band": list(CALIBRATION_BAND), "cells": len(in_band), "in_band": sum(in_band)},
        "best_mode": best,
        # against at least one baseline, or it would win alone
        "mpc_wins": sum(b == "mpc" for v in best.values() for b in v.values()) if "mpc" in modes and len(modes) > 1 else 0,
        "cells": len(names) * len(TARGETS),
    }  # fmt: skip
    for name, samples in (("mpc_solve_ms", solve), ("mpc_solve_cpu_ms", solve_cpu)):
        if samples:
            times = np.array(samples) * 1e3
            result[name] = {"p50": float(np.percentile(times, 50)), "p99": float(np.percentile(times, 99)),
                            "max": float(times.max()), "n": len(times)}  # fmt: skip
    if solve:
        result["mpc_failures"] = failures  # solves that fell back to a move at the rated speed
    return result, traces


def plot_trials(traces: dict, path: str) -> str:
    """Fig. 14-like: per object, target vs actual force (index finger) and cylinder displacement."""
    from common.plots import figure, save

    objects = sorted({o for o, _, _ in traces}, key=list(OBJECTS).index)
    modes = [m for m in MODES if any(key[1] == m for key in traces)]
    fig, axes = figure(len(objects), 3, size=(15, 3.2 * len(objects)))
    colours = {"mpc": "tab:blue", "admittance": "tab:orange", "pid": "tab:green"}
    finger = 1  # index
    for row, o in enumerate(objects):
        for col, kind in enumerate(TARGETS):
            ax = axes[row][col]
            for m in modes:
                tr = traces[(o, m, kind)]
                ax.plot(tr.t, tr.force[:, finger], color=colours[m], lw=1, label=m)
            ax.plot(tr.t, tr.target, "k--", lw=1, label="target")
            ax.set_title(f"{o}: {kind} target (index finger)")
            ax.set_ylabel("force (N)")
        ax = axes[row][2]
        for m in modes:
            tr = traces[(o, m, "varying")]
            ax.plot(tr.t, tr.x[:, finger], color=colours[m], lw=1, label=m)
        ax.set_title(f"{o}: cylinder displacement (varying)")
        ax.set_ylabel("mm")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0][0].legend(loc="lower right", fontsize=8)
    return str(save(fig, path))
