"""The prosthesis's commands (`eval prosthesis`, `bench prosthesis`) and its part of the `myolink up` summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common.cli import CommandLine
from common.errors import UserError
from services.prosthesis.config import PREDICTORS
from services.prosthesis.mpc import MPC_SOLVERS


def register(cli: CommandLine) -> None:
    p = cli.eval.add_parser("prosthesis", help="prosthesis force control: the paper's Table 1 and Fig. 14")
    p.add_argument("--seconds", type=float, default=14.0, help="length of each trial")
    p.add_argument("--seed", type=int, default=0, help="first seed; trial i uses seed + i")
    p.add_argument(
        "--trials", type=int, default=5, help="seeded benches per cell (stiffness, offsets, sensors)"
    )
    p.add_argument("--objects", help="comma-separated objects (default: all four)")
    p.add_argument("--modes", help="comma-separated force laws (default: mpc,admittance,pid)")
    p.add_argument(
        "--ideal-plant", action="store_true", help="without the bench's difficulties (the old plant)"
    )
    p.add_argument(
        "--without", help="plant models made ideal, comma-separated: sensor,contact,motion,bounce,drive"
    )
    p.add_argument("--mpc-predictor", default="full", choices=PREDICTORS,
                   help="LIA + MPC's models: full; sensor (no stiction kick); paper (raw readings)")  # fmt: skip
    p.add_argument("--mpc-solver", default="exact", choices=MPC_SOLVERS,
                   help="the MPC's QP solver: exact (active-set); osqp (the figures before 2026-12-22)")  # fmt: skip
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--out", default="runs/eval/prosthesis.json", help="JSON result; the plot goes beside it")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_eval_prosthesis)

    p = cli.bench.add_parser("prosthesis", help="the prosthesis service's CPU per 10 ms step, per part")
    p.add_argument("--seconds", type=float, default=10.0, help="hand time per scenario (idle, grasp)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--mpc-solver", default="exact", choices=MPC_SOLVERS, help="the MPC's QP solver")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_prosthesis)


def report(summary: dict) -> dict:
    if not summary.get("recording"):
        return {}
    from services.prosthesis.report import prosthesis_report

    return prosthesis_report(summary["recording"])


def summary_lines(summary: dict) -> list[str]:
    p = summary.get("prosthesis", {})
    lines = [f"  prosthesis ({mode}): finger force RMSE {f['rmse_n']:.2f} N over {f['samples']} finger-samples in contact"
             for mode, f in p.get("force_tracking", {}).items()]  # fmt: skip
    if op := p.get("operator_tracking"):
        lines.append(f"  prosthesis: grasp force vs the operator's true force RMSE {op['rmse_n']:.2f} N "
                     f"(mean operator force {op['mean_operator_n']:.1f} N, {op['samples']} states)")  # fmt: skip
    if ch := p.get("chain"):
        est = ch.get("target", {})
        lines.append(f"  prosthesis, whole chain with approaches and releases (every fresh-intent state): RMSE {ch['rmse_n']:.2f} N, r² {ch['r2']:.3f}, "
                     f"lag {ch.get('lag_ms', float('nan')):.0f} ms (r² {ch.get('r2_at_lag', float('nan')):.3f} there); "
                     f"its targets RMSE {est.get('rmse_n', float('nan')):.2f} N, r² {est.get('r2', float('nan')):.3f}, "
                     f"lag {est.get('lag_ms', float('nan')):.0f} ms")  # fmt: skip
    return lines


def _choices(flag: str, text: str | None, known) -> list[str] | None:
    """A comma-separated choice of names, each one of `known` (else exit 2 with one line)."""
    if not text:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        raise UserError(
            f"{flag} {text!r}: unknown {', '.join(unknown) or 'empty'}; choose from {', '.join(known)}"
        )
    return names


def cmd_eval_prosthesis(args: argparse.Namespace) -> int:
    from services.prosthesis.config import PlantConfig
    from services.prosthesis.control import MODES
    from services.prosthesis.evaluate import evaluate_prosthesis, plot_trials
    from services.prosthesis.objects import OBJECTS

    objects = _choices("--objects", args.objects, OBJECTS)
    modes = _choices("--modes", args.modes, MODES)
    plant = PlantConfig.ideal() if args.ideal_plant else PlantConfig()
    if args.without:
        plant = plant.without(*args.without.split(","))
    result, traces = evaluate_prosthesis(seconds=args.seconds, seed=args.seed, trials=args.trials, objects=objects,
                                         modes=modes, plant=plant, predictor=args.mpc_predictor,
                                         mpc_solver=args.mpc_solver, progress=not args.no_progress)  # fmt: skip
    out = Path(args.out)
    result["plot"] = plot_trials(traces, str(out.with_suffix(".png")))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2))
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"{result['trials']} trials per cell; each column mean ± spread over trials, (paper), ×paper for RMSE"
    )
    print(f"{'object':<18} {'mode':<11} {'target':<9} {'RMSE':>26} {'max':>20} {'mean':>21} {'SD':>20}")
    for o, modes_ in result["table"].items():
        for m, cells in modes_.items():
            for k, c in cells.items():
                paper = result["paper_table_1"][o][m][k]
                cols = [
                    f"{c[col]['mean']:6.3f}±{c[col]['spread']:.3f} ({paper[col]:6.3f})"
                    for col in ("max", "mean", "sd")
                ]
                rmse = f"{c['rmse']['mean']:.3f}±{c['rmse']['spread']:.3f} ({paper['rmse']:.3f}) {result['rmse_ratio_to_paper'][o][m][k]:.2f}×"
                print(f"{o:<18} {m:<11} {k:<9} {rmse:>26} {' '.join(cols)}")
    band = result["baselines_in_band"]
    print(
        f"baselines within {band['band'][0]}–{band['band'][1]}× the paper's RMSE: {band['in_band']}/{band['cells']} cells"
    )
    if "mpc_solve_ms" in result:
        ms, cpu = result["mpc_solve_ms"], result["mpc_solve_cpu_ms"]
        wins = (
            f"LIA + MPC lowest RMSE in {result['mpc_wins']}/{result['cells']} cells; "
            if modes is None or len(modes) > 1
            else ""
        )
        print(f"{wins}MPC ({result['mpc_solver']}) solve p50 {ms['p50']:.3f} ms, "
              f"p99 {ms['p99']:.3f} ms (CPU time p50 {cpu['p50']:.3f}, p99 {cpu['p99']:.3f} ms); "
              f"{result['mpc_failures']} failed solves")  # fmt: skip
    print(f"plot: {result['plot']}")
    return 0


def cmd_bench_prosthesis(args: argparse.Namespace) -> int:
    from services.prosthesis.bench import PARTS, run_prosthesis_bench

    if not args.seconds > 0:
        raise UserError(f"--seconds {args.seconds}: must be above 0")
    result = run_prosthesis_bench(args.seconds, args.seed, args.mpc_solver)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"prosthesis service, {result['unit']} ({args.seconds:g} s of hand time per scenario, seed {args.seed},"
        f" MPC solver {args.mpc_solver}):"
    )
    print(f"{'scenario':<9} {'step':>8} " + " ".join(f"{p:>11}" for p in PARTS) + f" {'% of a core':>12}")
    for scenario in ("idle", "grasp"):
        r = result[scenario]
        print(f"{scenario:<9} {r['step']:>8.1f} " + " ".join(f"{r[p]:>11.1f}" for p in PARTS)
              + f" {r['core_pct_at_100_hz']:>12.2f}")  # fmt: skip
    return 0
