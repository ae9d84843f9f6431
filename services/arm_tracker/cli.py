"""The arm tracker's commands: `eval arm`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common.cli import CommandLine


def register(cli: CommandLine) -> None:
    p = cli.eval.add_parser(
        "arm", help="arm tracker on the synthetic operator: calibration, RMSE, delay per filter"
    )
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/eval/arm.json", help="JSON result; the plot goes beside it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval_arm)


def cmd_eval_arm(args: argparse.Namespace) -> int:
    from services.arm_tracker.evaluate import evaluate_arm, plot_tracking

    result, traces = evaluate_arm(seconds=args.seconds, seed=args.seed)
    out = Path(args.out)
    result["plot"] = str(plot_tracking(traces, out.with_suffix(".png")))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"calibration error (max over sensors): {result['calib_error_deg']['max']:.3f}°")
        for name, f in result["filters"].items():
            print(
                f"  {name:<9} joint RMSE mean {f['joint_rmse_deg']['mean']:.2f}°   delay {f['delay_ms']:.1f} ms"
            )
        print(f"  plot: {result['plot']}")
    return 0
