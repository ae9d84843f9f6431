"""The arm tracker's commands: `eval arm` (the synthetic operator, or real recordings with `--data`),
`bench arm` (CPU per IMU sample)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common.cli import CommandLine
from common.errors import UserError


def register(cli: CommandLine) -> None:
    p = cli.eval.add_parser(
        "arm",
        help="arm tracker on the synthetic operator (calibration, RMSE, delay per filter), "
        "or on real arm recordings with --data",
    )
    p.add_argument(
        "--data",
        help="folder (or one .npz) of arm recordings (docs/arm_recordings.md): each trial calibrated from "
        "its own events and scored against its reference per calibration method",
    )
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/eval/arm.json", help="JSON result; the plot goes beside it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval_arm)
    p = cli.bench.add_parser("arm", help="the arm tracker's CPU per IMU sample (the service on a fake bus)")
    p.add_argument("--seconds", type=float, default=30.0, help="of the operator's movement after calibration")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--frames", action="store_true", help="each tick as one sensors/imus frame (the default live)"
    )
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_arm)


def cmd_bench_arm(args: argparse.Namespace) -> int:
    from services.arm_tracker.bench import main

    if not args.seconds > 0 or args.repeats < 1:
        raise UserError("--seconds must be > 0 and --repeats ≥ 1")
    return main(
        [f"--seconds={args.seconds}", f"--repeats={args.repeats}"]
        + (["--json"] if args.json else [])
        + (["--frames"] if args.frames else [])
    )


def cmd_eval_arm(args: argparse.Namespace) -> int:
    if args.data:
        return cmd_eval_arm_data(args)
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


def cmd_eval_arm_data(args: argparse.Namespace) -> int:
    from common.arm_dataset import list_arm_recordings, load_arm_recording
    from services.arm_tracker.evaluate_recordings import evaluate_recording, held_out_affine, plot_recording

    out = Path(args.out if args.out != "runs/eval/arm.json" else "runs/eval/arm_data.json")
    trials, evaluated = [], []
    for path in list_arm_recordings(args.data):
        rec = load_arm_recording(path)
        result, traces = evaluate_recording(rec)
        result["plot"] = str(plot_recording(traces, out.with_name(f"{out.stem}_{rec.name}.png"), rec.name))
        trials.append(result)
        evaluated.append((rec, result, traces))
    held_out_affine(evaluated)
    out.parent.mkdir(parents=True, exist_ok=True)
    report = {"data": str(args.data), "trials": trials}
    out.write_text(json.dumps(report, indent=2))
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    for t in trials:
        print(f"{t['trial']}  (scored: {', '.join(t['scored']) or 'nothing: no reference'})")
        for source, methods in t["sources"].items():
            for method, m in methods.items():
                if not m["available"]:
                    print(f"  {source:<7} {method:<10} n/a: {m['reason']}")
                    continue
                cells = [
                    f"{j} {s['rmse_deg']:.1f}° r {s['r']:.3f} (lag {s['lag_ms']:.0f} ms removed: "
                    f"{s['rmse_deg_lag_removed']:.1f}°)"
                    for j, s in m["joints"].items()
                ]
                print(f"  {source:<7} {method:<10} " + ("   ".join(cells) or "tracked"))
        print(f"  plot: {t['plot']}")
    print(f"  json: {out}")
    return 0
