"""`myolink study latency`: run the whole system per value of a swept parameter, repeated over
seeds, and compare with confidence intervals.

A sweep is `PARAM=V1,V2,...`. PARAM is a config path (`acquisition.block_size`,
`bus.lowlatency`) or an injected fault, `fault.<stream>.<field>` (`fault.hand/intent.delay_ms`);
`--grid` crosses it with a second one (delay × jitter). Each cell runs `--repeat N` times, seed k
setting both the synthetic operator's and the fault injector's random streams. Every run is a
separate `myolink up --json` (fresh processes, its own rig, hub, run folder and recording), and
leaves `row.json` in its folder: a study started again skips the runs it finds done. The study
writes a JSON, a Markdown table (mean ± 95 % CI per cell, Student's t over the seeds) and a PNG:
outcome and force error against the value (the 100–125 ms optimal-delay band of Farrell & Weir
2007 marked on delay sweeps), the pooled actuation-latency distributions, the per-hop breakdown.

With `--task fitts|tac|motion|bbt` each run is an online test instead (`myolink eval TASK`: the
closed-loop operator and the trials service, services/trials/), and a cell reports the test's
metrics (throughput, completion rate, times, overshoots, path efficiency; for bbt the blocks
carried in 60 s, lifts, drops, grasp and transport times). Each value is then
compared with the first one (difference of means, Welch's 95 % CI): `shape` says which values
differ, so "flat, then falling" (Farrell & Weir 2007) is read off the data, not the eye.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common.errors import UserError

REPO = Path(__file__).resolve().parent.parent


def parse_sweep(text: str) -> tuple[str, list[str]]:
    param, _, values = text.partition("=")
    items = [v.strip() for v in values.split(",") if v.strip()]
    if not param or not items:
        raise UserError(f"--sweep {text!r} must look like PARAM=V1,V2,...")
    if param.startswith("fault.") and param.count(".") < 2:
        raise UserError(
            f"--sweep {param}: a fault sweep is fault.<stream>.<field>, e.g. fault.hand/intent.delay_ms"
        )
    return param, items


def run_args(param: str, value: str) -> list[str]:
    """The `myolink up` arguments that set one value of the sweep."""
    if param.startswith("fault."):
        stream, _, field = param[len("fault.") :].rpartition(".")
        return ["--fault", f"{stream}:{field}={value}"]
    return ["--set", f"{param}={value}"]


@dataclass(frozen=True)
class Trial:
    """One run of a study: the swept value, the grid's value (if any) and the seed."""

    value: str
    grid_value: str | None
    seed: int

    def folder(self, param: str, grid_param: str | None) -> str:
        name = f"{param}={self.value}" + (f",{grid_param}={self.grid_value}" if grid_param else "")
        return "run-" + re.sub(r"[^A-Za-z0-9._=,-]+", "_", name) + f"-seed{self.seed}"


def _row(trial: Trial, summary: dict, recording_latency: dict) -> dict[str, Any]:
    lat = summary.get("latency", {})
    trials = summary.get("trials") or {}
    act = recording_latency.get("actuation_ms", {})
    return {
        "value": trial.value,
        "grid_value": trial.grid_value,
        "seed": trial.seed,
        "outcome": summary.get("outcome", {}),
        "force_rmse_n": summary.get("force", {}).get("rmse_n"),
        "joint_rmse_deg": summary.get("tracking", {}).get("joint_rmse_deg", {}).get("mean"),
        "gesture_delay_ms": summary.get("gesture", {}).get("delay_ms", {}),
        "latency_ms": {name: {k: v for k, v in st.items() if k in ("p50", "p90", "p99", "n")} for name, st in act.items()},
        "per_hop_ms": lat.get("per_hop_ms", {}),
        "recording": summary.get("recording"),
        "trials": trials.get("metrics", {}),
    }  # fmt: skip


# what each cell of a study reports, mean and 95 % CI over its seeds: name → value of one run
METRICS: dict[str, Callable[[dict], float | None]] = {
    "grasped": lambda r: float(r["outcome"]["grasped"]) if "grasped" in r["outcome"] else None,
    "held_s": lambda r: r["outcome"].get("held_s"),
    "force_rmse_n": lambda r: r["force_rmse_n"],
    "joint_rmse_deg": lambda r: r["joint_rmse_deg"],
    "sEMG_to_finger_p50_ms": lambda r: r["latency_ms"].get("sEMG → finger actuation", {}).get("p50"),
    "IMU_to_joint_p50_ms": lambda r: r["latency_ms"].get("IMU → arm joint actuation", {}).get("p50"),
}
# what an online test's cell reports (services/trials/protocols.py)
TASK_METRICS = ("throughput_bps", "completion_rate", "movement_time_s", "completion_time_s", "selection_time_s",
                "overshoots_per_trial", "path_efficiency", "trials",
                "blocks", "lifts", "drops", "grasp_s_mean", "transport_s_mean")  # fmt: skip
for _name in TASK_METRICS:
    METRICS[_name] = lambda r, name=_name: r.get("trials", {}).get(name)
# the metric whose curve against the swept value a study is about, and the one beside it
HEADLINE = {None: ("held_s", "force_rmse_n"), "fitts": ("throughput_bps", "completion_rate"),
            "tac": ("completion_time_s", "completion_rate"), "motion": ("completion_time_s", "completion_rate"),
            "bbt": ("blocks", "transport_s_mean")}  # fmt: skip


def mean_ci(values: list[float]) -> dict[str, Any]:
    """Mean and the half-width of its 95 % confidence interval (Student's t over the runs; None
    with fewer than two)."""
    import numpy as np
    from scipy import stats

    a = np.asarray([v for v in values if v is not None], dtype=float)
    if a.size == 0:
        return {"mean": None, "ci95": None, "n": 0}
    ci = float(stats.t.ppf(0.975, a.size - 1) * a.std(ddof=1) / np.sqrt(a.size)) if a.size > 1 else None
    return {"mean": round(float(a.mean()), 4), "ci95": None if ci is None else round(ci, 4), "n": int(a.size)}


def difference_ci(a: list[float], b: list[float]) -> dict[str, Any]:
    """mean(b) − mean(a) and the half-width of its 95 % CI (Welch: unequal variances)."""
    import numpy as np
    from scipy import stats

    xa = np.asarray([v for v in a if v is not None], dtype=float)
    xb = np.asarray([v for v in b if v is not None], dtype=float)
    if xa.size < 2 or xb.size < 2:
        return {"diff": None, "ci95": None, "differs": None}
    va, vb = xa.var(ddof=1) / xa.size, xb.var(ddof=1) / xb.size
    se = float(np.sqrt(va + vb))
    diff = float(xb.mean() - xa.mean())
    if se == 0:
        return {"diff": round(diff, 4), "ci95": 0.0, "differs": diff != 0}
    dof = (va + vb) ** 2 / (va**2 / (xa.size - 1) + vb**2 / (xb.size - 1))
    half = float(stats.t.ppf(0.975, dof) * se)
    return {"diff": round(diff, 4), "ci95": round(half, 4), "differs": abs(diff) > half}


def shape(rows: list[dict], values: list[str], metric: str) -> list[dict[str, Any]]:
    """Each value's `metric` against the first value's, over the seeds (grid cells pooled)."""
    get = METRICS[metric]
    first = [get(r) for r in rows if r["value"] == values[0]]
    return [
        {"value": v, **difference_ci(first, [get(r) for r in rows if r["value"] == v])} for v in values[1:]
    ]


def _run_one(trial: Trial, param: str, grid_param: str | None, duration_s: float, out: Path,
             extra: list[str], rig: str, task: str | None = None) -> tuple[dict, dict]:  # fmt: skip
    """One `myolink up` or `myolink eval TASK` (or the files of a finished one: a study is resumable)."""
    from common.latency import analyse

    run_dir = out / trial.folder(param, grid_param)
    row_file, samples_file = run_dir / "row.json", run_dir / "samples.json"
    if row_file.exists() and samples_file.exists():
        return json.loads(row_file.read_text()), json.loads(samples_file.read_text())
    cell_args = run_args(param, trial.value) + (run_args(grid_param, trial.grid_value) if grid_param else [])
    seeds = ["--set", f"acquisition.synthetic.seed={trial.seed}", "--set", f"bus.fault_seed={trial.seed}"]
    if task:  # the online test's command seeds its operator, trials and faults itself
        argv = [sys.executable, "-m", "common.cli", "eval", task, "--json", "--no-progress", "--duration",
                str(duration_s), "--rig", rig, "--out", str(run_dir), "--seed", str(trial.seed), *cell_args, *extra]  # fmt: skip
    else:
        argv = [sys.executable, "-m", "common.cli", "up", "--json", "--no-progress", "--duration", str(duration_s),
                "--rig", rig, "--set", f'up.run_dir="{run_dir}"', *seeds, *cell_args, *extra]  # fmt: skip
    done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=duration_s + 300)
    if not done.stdout.strip():
        raise UserError(f"run {run_dir.name} failed: {done.stderr.strip()[-800:]}")
    summary = json.loads(done.stdout)
    latency = analyse(summary["recording"]) if summary.get("recording") else {}
    samples = latency.pop("_actuation_samples", {})
    row = _row(trial, summary, latency)
    samples_file.write_text(json.dumps({k: list(v) for k, v in samples.items()}))
    row_file.write_text(json.dumps(row))  # last: its presence marks the run as done
    return row, samples


def run_study(sweep: str, duration_s: float, out: Path, extra: list[str], progress: bool = True,
              repeat: int = 1, grid: str | None = None, jobs: int = 1, seed0: int = 0,
              task: str | None = None) -> dict:  # fmt: skip
    """Every value of `sweep` (× every value of `grid`) with `repeat` seeds, each a fresh system;
    a run already in `out` is read back, not redone. `jobs` runs at once (each its own rig and hub)."""
    from tqdm import tqdm

    param, values = parse_sweep(sweep)
    grid_param, grid_values = parse_sweep(grid) if grid else (None, [None])
    if repeat < 1 or jobs < 1:
        raise UserError("--repeat and --jobs must be at least 1")
    out.mkdir(parents=True, exist_ok=True)
    trials = [Trial(v, g, seed0 + k) for v in values for g in grid_values for k in range(repeat)]
    results: dict[Trial, tuple[dict, dict]] = {}
    with ThreadPoolExecutor(max_workers=jobs) as pool, tqdm(total=len(trials), desc=f"study {param}", unit="run",
                                                             disable=not progress) as bar:  # fmt: skip
        futures = {pool.submit(_run_one, t, param, grid_param, duration_s, out, extra, f"study{i}", task): t
                   for i, t in enumerate(trials)}  # fmt: skip
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update()
    rows = [results[t][0] for t in trials]
    cells = []
    for v in values:
        for g in grid_values:
            mine = [r for r in rows if r["value"] == v and r["grid_value"] == g]
            cells.append({"value": v, "grid_value": g,
                          "metrics": {name: mean_ci([get(r) for r in mine]) for name, get in METRICS.items()}})  # fmt: skip
    samples: dict[str, dict[str, list[float]]] = {}  # per value, pooled over seeds and grid
    for t in trials:
        for name, xs in results[t][1].items():
            samples.setdefault(t.value, {}).setdefault(name, []).extend(xs)
    result = {"param": param, "values": values, "grid": {"param": grid_param, "values": grid_values} if grid else None,
              "repeat": repeat, "seeds": list(range(seed0, seed0 + repeat)), "duration_s": duration_s,
              "task": task, "cells": cells, "runs": rows,
              "shape": {m: shape(rows, values, m) for m in HEADLINE[task]}}  # fmt: skip
    (out / "study.json").write_text(json.dumps(result, indent=2))
    (out / "study.md").write_text(markdown(result))
    result["plots"] = plot(result, samples, out)
    (out / "study.json").write_text(json.dumps(result, indent=2))
    return result


def _pm(m: dict, digits: int = 1) -> str:
    if m["mean"] is None:
        return "–"
    return f"{m['mean']:.{digits}f}" + (f" ± {m['ci95']:.{digits}f}" if m["ci95"] is not None else "")


# the table's columns: (metric, heading, digits), per kind of study
COLUMNS: dict[str | None, tuple[tuple[str, str, int], ...]] = {
    None: (("grasped", "grasped", 2), ("held_s", "held s", 1), ("force_rmse_n", "force RMSE N", 2),
           ("sEMG_to_finger_p50_ms", "sEMG→finger p50 ms", 1), ("IMU_to_joint_p50_ms", "IMU→joint p50 ms", 1)),
    "fitts": (("throughput_bps", "throughput bits/s", 2), ("completion_rate", "completion", 2),
              ("movement_time_s", "MT s", 2), ("overshoots_per_trial", "overshoots/trial", 2),
              ("path_efficiency", "path efficiency", 2), ("trials", "trials/run", 1),
              ("IMU_to_joint_p50_ms", "IMU→joint p50 ms", 1)),
    "tac": (("completion_rate", "completion", 2), ("completion_time_s", "completion time s", 2),
            ("path_efficiency", "path efficiency", 2), ("overshoots_per_trial", "overshoots/trial", 2),
            ("trials", "trials/run", 1)),
    "motion": (("completion_rate", "completion", 2), ("selection_time_s", "selection time s", 2),
               ("completion_time_s", "completion time s", 2), ("trials", "trials/run", 1)),
    "bbt": (("blocks", "blocks in 60 s", 2), ("lifts", "lifts", 1), ("drops", "drops", 1),
            ("grasp_s_mean", "grasp s", 2), ("transport_s_mean", "transport s", 2),
            ("IMU_to_joint_p50_ms", "IMU→joint p50 ms", 1)),
}  # fmt: skip


def markdown(result: dict) -> str:
    grid = result["grid"]
    task = result.get("task")
    cols = COLUMNS[task]
    what = f"`eval {task}` runs" if task else "runs"
    lines = [f"# Study: {result['param']}" + (f" × {grid['param']}" if grid else "")
             + f" ({result['duration_s']:.0f} s {what}, {result['repeat']} seed(s) per cell; mean ± 95 % CI)", "",
             "| value |" + (" grid |" if grid else "") + " runs |" + "".join(f" {h} |" for _, h, _ in cols),
             "|---|" + ("---|" if grid else "") + "---|" + "---|" * len(cols)]  # fmt: skip
    for c in result["cells"]:
        m = c["metrics"]
        n = max(v["n"] for v in m.values())
        lines.append(f"| {c['value']} |" + (f" {c['grid_value']} |" if grid else "") + f" {n} |"
                     + "".join(f" {_pm(m[k], d)} |" for k, _, d in cols))  # fmt: skip
    for metric, diffs in result.get("shape", {}).items():
        lines += [
            "",
            f"{metric} against {result['param']}={result['values'][0]} (difference of means, Welch 95 % CI):",
        ]
        for d in diffs:
            if d["diff"] is None:
                lines.append(f"- {d['value']}: too few runs")
            else:
                verdict = "differs" if d["differs"] else "no difference shown"
                lines.append(f"- {d['value']}: {d['diff']:+.3f} ± {d['ci95']:.3f} ({verdict})")
    return "\n".join(lines) + "\n"


DELAY_BAND_MS = (100.0, 125.0)  # Farrell & Weir 2007: performance flat up to this optimal controller delay


def _numeric(values: list[str]) -> list[float] | None:
    try:
        return [float(v) for v in values]
    except ValueError:
        return None


def plot(result: dict, samples: dict, out: Path) -> list[str]:
    import numpy as np

    from common.plots import figure, save

    values = result["values"]
    numeric = _numeric(values)
    x = np.array(numeric) if numeric is not None else np.arange(len(values), dtype=float)
    grid = result["grid"]
    first, second = HEADLINE[result.get("task")]
    fig, axes = figure(1, 3, size=(15, 4))
    ax = axes[0][0]
    ax2 = ax.twinx()
    for g in grid["values"] if grid else [None]:
        cells = [c for c in result["cells"] if c["grid_value"] == g]
        suffix = f" ({grid['param']}={g})" if grid else ""
        for axis, name, style, label in (
            (ax, first, "o-", first),
            (ax2, second, "s--", second),
        ):
            means = [c["metrics"][name]["mean"] for c in cells]
            errs = [c["metrics"][name]["ci95"] or 0.0 for c in cells]
            axis.errorbar(x, [np.nan if m is None else m for m in means], yerr=errs, fmt=style, capsize=3,
                          label=label + suffix)  # fmt: skip
    if numeric is not None and "delay_ms" in result["param"]:
        ax.axvspan(*DELAY_BAND_MS, color="tab:green", alpha=0.15, label="optimal delay, Farrell & Weir 2007")
    ax.set_xticks(x, values)
    ax.set_xlabel(result["param"])
    ax.set_ylabel(first)
    ax2.set_ylabel(second)
    ax.set_title(f"{result.get('task') or 'task'} outcome (mean ± 95 % CI, {result['repeat']} seed(s))")
    lines = ax.get_legend_handles_labels(), ax2.get_legend_handles_labels()
    ax.legend(lines[0][0] + lines[1][0], lines[0][1] + lines[1][1], fontsize=7)
    ax = axes[0][1]
    name = "sEMG → finger actuation"
    if not any(samples.get(v, {}).get(name) for v in values):  # an arm-only run (Fitts, TAC)
        name = "IMU → arm joint actuation"
    data = [samples.get(v, {}).get(name, []) or [np.nan] for v in values]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks(np.arange(len(values)) + 1, values)
    ax.set_title(f"{name} (ms), all seeds")
    ax.set_xlabel(result["param"])
    ax = axes[0][2]
    if result.get("task") in ("fitts", "tac"):
        _task_panel(ax, result, x, values)
    else:
        _hop_panel(ax, result, values)
    return [str(save(fig, out / "study.png"))]


def _task_panel(ax, result: dict, x, values: list[str]) -> None:
    """How the movements went: overshoots and path efficiency per value (grid cells pooled)."""
    import numpy as np

    ax2 = ax.twinx()
    for axis, metric, style in ((ax, "overshoots_per_trial", "o-"), (ax2, "path_efficiency", "s--")):
        means, errs = [], []
        for v in values:
            m = mean_ci([METRICS[metric](r) for r in result["runs"] if r["value"] == v])
            means.append(np.nan if m["mean"] is None else m["mean"])
            errs.append(m["ci95"] or 0.0)
        axis.errorbar(x, means, yerr=errs, fmt=style, capsize=3, color="tab:red" if axis is ax else "tab:purple",
                      label=metric)  # fmt: skip
        axis.set_ylabel(metric)
    ax.set_xticks(x, values)
    ax.set_xlabel(result["param"])
    ax.set_title("overshoots and path efficiency (mean ± 95 % CI)")
    lines = ax.get_legend_handles_labels(), ax2.get_legend_handles_labels()
    ax.legend(lines[0][0] + lines[1][0], lines[0][1] + lines[1][1], fontsize=7)


def _hop_panel(ax, result: dict, values: list[str]) -> None:
    import numpy as np

    bottom = np.zeros(len(values))
    segments = ((1, "transport_ms", "acquisition → hand_tracker"), (1, "processing_ms", "hand_tracker"),
                (2, "transport_ms", "hand_tracker → robot"))  # fmt: skip
    pos = np.arange(len(values))
    for hop_i, part, label in segments:
        vals = []
        for v in values:
            p50s = []
            for r in (r for r in result["runs"] if r["value"] == v):
                hops = r["per_hop_ms"].get("robot/state", [])
                p50s.append(hops[hop_i].get(part, {}).get("p50", 0.0) if len(hops) > hop_i else 0.0)
            vals.append(float(np.mean(p50s)) if p50s else 0.0)
        ax.bar(pos, vals, 0.6, bottom=bottom, label=label)
        bottom += np.array(vals)
    ax.set_xticks(pos, values)
    ax.set_title("sEMG → robot per hop, p50 (ms), mean over runs")
    ax.legend(fontsize=8)
