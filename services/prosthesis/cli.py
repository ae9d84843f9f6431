"""The prosthesis's commands (`eval prosthesis`) and its part of the `myolink up` summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common.cli import CommandLine


def register(cli: CommandLine) -> None:
    p = cli.eval.add_parser("prosthesis", help="prosthesis force control: the paper's Table 1 and Fig. 14")
    p.add_argument("--seconds", type=float, default=14.0, help="length of each trial")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--objects", help="comma-separated objects (default: all four)")
    p.add_argument("--out", default="runs/eval/prosthesis.json", help="JSON result; the plot goes beside it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval_prosthesis)


def report(summary: dict) -> dict:
    if not summary.get("recording"):
        return {}
    from services.prosthesis.report import prosthesis_report

    return prosthesis_report(summary["recording"])


def summary_lines(summary: dict) -> list[str]:
    return [f"  prosthesis ({mode}): finger force RMSE {f['rmse_n']:.2f} N over {f['samples']} finger-samples in contact"
            for mode, f in summary.get("prosthesis", {}).get("force_tracking", {}).items()]  # fmt: skip


def cmd_eval_prosthesis(args: argparse.Namespace) -> int:
    from services.prosthesis.evaluate import evaluate_prosthesis, plot_trials

    objects = args.objects.split(",") if args.objects else None
    result, traces = evaluate_prosthesis(seconds=args.seconds, seed=args.seed, objects=objects)
    out = Path(args.out)
    result["plot"] = plot_trials(traces, str(out.with_suffix(".png")))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{'object':<18} {'mode':<11} {'constant RMSE (paper)':>22} {'varying RMSE (paper)':>22}")
    for o, modes in result["paper_rmse_comparison"].items():
        for m, cells in modes.items():
            c, v = cells["constant"], cells["varying"]
            print(
                f"{o:<18} {m:<11} {c['ours']:>12.3f} ({c['paper']:.2f}) {v['ours']:>13.3f} ({v['paper']:.2f})"
            )
    ms = result["mpc_solve_ms"]
    print(f"MPC solve p50 {ms['p50']:.3f} ms, p99 {ms['p99']:.3f} ms; plot: {result['plot']}")
    return 0
