"""`myolink study latency`: run the whole system once per value of a swept parameter and compare.

A sweep is `PARAM=V1,V2,...`. PARAM is a config path (`acquisition.block_size`,
`bus.lowlatency`) or an injected fault, `fault.<stream>.<field>` (`fault.hand/intent.delay_ms`).
Every run is a separate `myolink up --json` (fresh processes, its own run folder and recording);
the study writes a JSON and a Markdown table and PNG plots: task outcome and force error against
the value, the actuation-latency distributions, and the per-hop breakdown.
"""

from __future__ import annotations

import json
import subprocess
import sys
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


def _row(value: str, summary: dict, recording_latency: dict) -> dict[str, Any]:
    lat = summary.get("latency", {})
    act = recording_latency.get("actuation_ms", {})
    return {
        "value": value,
        "outcome": summary.get("outcome", {}),
        "force_rmse_n": summary.get("force", {}).get("rmse_n"),
        "joint_rmse_deg": summary.get("tracking", {}).get("joint_rmse_deg", {}).get("mean"),
        "gesture_delay_ms": summary.get("gesture", {}).get("delay_ms", {}),
        "latency_ms": {name: {k: v for k, v in st.items() if k in ("p50", "p90", "p99", "n")} for name, st in act.items()},
        "per_hop_ms": lat.get("per_hop_ms", {}),
        "recording": summary.get("recording"),
    }  # fmt: skip


def run_study(sweep: str, duration_s: float, out: Path, extra: list[str], progress: bool = True) -> dict:
    from tqdm import tqdm

    from common.latency import analyse

    param, values = parse_sweep(sweep)
    out.mkdir(parents=True, exist_ok=True)
    rows, samples = [], {}
    for value in tqdm(values, desc=f"study {param}", unit="run", disable=not progress):
        run_dir = out / f"run-{len(rows)}"
        argv = [sys.executable, "-m", "common.cli", "up", "--json", "--no-progress", "--duration", str(duration_s),
                "--set", f'up.run_dir="{run_dir}"', *run_args(param, value), *extra]  # fmt: skip
        done = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=duration_s + 180)
        if not done.stdout.strip():
            raise UserError(f"run {param}={value} failed: {done.stderr.strip()[-800:]}")
        summary = json.loads(done.stdout)
        latency = analyse(summary["recording"]) if summary.get("recording") else {}
        samples[value] = latency.pop("_actuation_samples", {})
        rows.append(_row(value, summary, latency))
    result = {"param": param, "values": values, "duration_s": duration_s, "runs": rows}
    (out / "study.json").write_text(json.dumps(result, indent=2))
    (out / "study.md").write_text(markdown(result))
    result["plots"] = plot(result, samples, out)
    (out / "study.json").write_text(json.dumps(result, indent=2))
    return result


def markdown(result: dict) -> str:
    lines = [f"# Study: {result['param']} ({result['duration_s']:.0f} s per run)", "",
             "| value | grasped | held s | dropped | force RMSE N | sEMG→finger p50 / p99 ms | IMU→joint p50 ms |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in result["runs"]:
        o, lat = r["outcome"], r["latency_ms"]
        e2e, imu = lat.get("sEMG → finger actuation", {}), lat.get("IMU → arm joint actuation", {})
        force = f"{r['force_rmse_n']:.2f}" if r["force_rmse_n"] is not None else "–"
        lines.append(f"| {r['value']} | {o.get('grasped', '–')} | {o.get('held_s', 0):.1f} | {o.get('dropped', '–')} | "
                     f"{force} | {e2e.get('p50', float('nan')):.1f} / {e2e.get('p99', float('nan')):.1f} | "
                     f"{imu.get('p50', float('nan')):.1f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def plot(result: dict, samples: dict, out: Path) -> list[str]:
    import numpy as np

    from common.plots import figure, save

    values = result["values"]
    x = np.arange(len(values))
    runs = result["runs"]
    fig, axes = figure(1, 3, size=(15, 4))
    ax = axes[0][0]
    ax.bar(x - 0.2, [r["outcome"].get("held_s", 0.0) for r in runs], 0.4, label="held (s)")
    ax2 = ax.twinx()
    ax2.plot(x, [r["force_rmse_n"] if r["force_rmse_n"] is not None else np.nan for r in runs], "o-",
             color="tab:red", label="force RMSE (N)")  # fmt: skip
    ax.set_xticks(x, values)
    ax.set_xlabel(result["param"])
    ax.set_ylabel("object held (s)")
    ax2.set_ylabel("grasp force RMSE (N)", color="tab:red")
    ax.set_title("task outcome")
    ax = axes[0][1]
    name = "sEMG → finger actuation"
    data = [samples.get(v, {}).get(name, []) or [np.nan] for v in values]
    ax.boxplot(data, showfliers=False)
    ax.set_xticks(x + 1, values)
    ax.set_title(f"{name} (ms)")
    ax.set_xlabel(result["param"])
    ax = axes[0][2]
    bottom = np.zeros(len(values))
    segments = ((1, "transport_ms", "acquisition → hand_tracker"), (1, "processing_ms", "hand_tracker"),
                (2, "transport_ms", "hand_tracker → robot"))  # fmt: skip
    for hop_i, part, label in segments:
        vals = []
        for r in runs:
            hops = r["per_hop_ms"].get("robot/state", [])
            st = hops[hop_i].get(part, {}) if len(hops) > hop_i else {}
            vals.append(st.get("p50", 0.0))
        ax.bar(x, vals, 0.6, bottom=bottom, label=label)
        bottom += np.array(vals)
    ax.set_xticks(x, values)
    ax.set_title("sEMG → robot per hop, p50 (ms)")
    ax.legend(fontsize=8)
    return [str(save(fig, out / "study.png"))]
