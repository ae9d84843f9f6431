"""`myolink eval prosthesis`: the paper's Table 1 on our simulated hand, and a Fig. 14-like plot.

Every object × {LIA+MPC, admittance, LIA+PID} × {constant, varying} target, seeded. Errors are
true contact force (proximal + middle + distal, from the simulator) minus target, pooled over the
five fingers of a power grasp, from `settle_s` after the start (so the approach is left out, as in
the paper's figures): RMSE, max |e|, mean |e| and std of e, in N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.prosthesis.control import MODES, FingerParams
from services.prosthesis.hand_control import HandController
from services.prosthesis.objects import OBJECTS, SoftObject
from services.prosthesis.plant import ProstheticHand

TARGETS = ("constant", "varying")
PAPER_RMSE_N = {  # Table 1, constant / varying target
    "sponge": {"mpc": (0.42, 0.81), "admittance": (0.98, 1.77), "pid": (0.51, 1.77)},
    "cotton_doll": {"mpc": (0.45, 1.35), "admittance": (0.81, 1.52), "pid": (0.91, 1.64)},
    "silica_gel_column": {"mpc": (1.03, 1.25), "admittance": (1.93, 2.63), "pid": (1.08, 2.08)},
    "empty_bottle": {"mpc": (1.31, 1.17), "admittance": (1.78, 1.17), "pid": (1.23, 1.80)},
}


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
    solve_s: list[float]


def run_trial(obj: SoftObject, mode: str, kind: str, seconds: float = 14.0, seed: int = 0,
              params: FingerParams | None = None) -> Trial:  # fmt: skip
    hand = ProstheticHand(obj, seed=seed)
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
    return Trial(t, target, force, measured, xs, us, ctl.solve_times_s())


def errors(trial: Trial, settle_s: float) -> dict:
    keep = trial.t >= settle_s
    e = (trial.force[keep] - trial.target[keep, None]).ravel()
    return {"rmse": float(np.sqrt(np.mean(e**2))), "max": float(np.max(np.abs(e))),
            "mean": float(np.mean(np.abs(e))), "std": float(np.std(e))}  # fmt: skip


def evaluate_prosthesis(seconds: float = 14.0, settle_s: float = 2.5, seed: int = 0,
                        objects: list[str] | None = None, progress: bool = True) -> tuple[dict, dict]:  # fmt: skip
    from tqdm import tqdm

    names = objects or list(OBJECTS)
    jobs = [(o, m, k) for o in names for m in MODES for k in TARGETS]
    table: dict = {}
    traces: dict = {}
    solve: list[float] = []
    for o, m, k in tqdm(jobs, desc="prosthesis trials", disable=not progress):
        trial = run_trial(OBJECTS[o], m, k, seconds, seed)
        table.setdefault(o, {}).setdefault(m, {})[k] = errors(trial, settle_s)
        traces[(o, m, k)] = trial
        solve += trial.solve_s
    best = {
        o: {k: min(MODES, key=lambda m, o=o, k=k: table[o][m][k]["rmse"]) for k in TARGETS} for o in names
    }
    comparison = {
        o: {m: {k: {"ours": round(table[o][m][k]["rmse"], 3), "paper": PAPER_RMSE_N[o][m][i]}
                for i, k in enumerate(TARGETS)} for m in MODES}
        for o in names
    }  # fmt: skip
    times = np.array(solve) * 1e3
    result = {
        "seed": seed, "seconds": seconds, "settle_s": settle_s,
        "table": table, "best_mode": best, "paper_rmse_comparison": comparison,
        "mpc_lowest_everywhere": all(b == "mpc" for v in best.values() for b in v.values()),
        "mpc_solve_ms": {"p50": float(np.percentile(times, 50)), "p99": float(np.percentile(times, 99)),
                         "max": float(times.max()), "n": len(times)},
    }  # fmt: skip
    return result, traces


def plot_trials(traces: dict, path: str) -> str:
    """Fig. 14-like: per object, target vs actual force (index finger) and cylinder displacement."""
    from common.plots import figure, save

    objects = sorted({o for o, _, _ in traces}, key=list(OBJECTS).index)
    fig, axes = figure(len(objects), 3, size=(15, 3.2 * len(objects)))
    colours = {"mpc": "tab:blue", "admittance": "tab:orange", "pid": "tab:green"}
    finger = 1  # index
    for row, o in enumerate(objects):
        for col, kind in enumerate(TARGETS):
            ax = axes[row][col]
            for m in MODES:
                tr = traces[(o, m, kind)]
                ax.plot(tr.t, tr.force[:, finger], color=colours[m], lw=1, label=m)
            ax.plot(tr.t, tr.target, "k--", lw=1, label="target")
            ax.set_title(f"{o}: {kind} target (index finger)")
            ax.set_ylabel("force (N)")
        ax = axes[row][2]
        for m in MODES:
            tr = traces[(o, m, "varying")]
            ax.plot(tr.t, tr.x[:, finger], color=colours[m], lw=1, label=m)
        ax.set_title(f"{o}: cylinder displacement (varying)")
        ax.set_ylabel("mm")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0][0].legend(loc="lower right", fontsize=8)
    return str(save(fig, path))
