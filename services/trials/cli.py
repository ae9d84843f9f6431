"""The online tests' commands (`myolink eval fitts|tac|motion|bbt`, `myolink trials panel`) and their
part of the `up` summary.

`eval TASK` runs the live system (`myolink up`: real processes, zenoh, MuJoCo) with the trials
service and, by default, the closed-loop synthetic operator; `--source lsl` puts a person in its
place (the targets on `protocol/target`, shown in Foxglove or by `myolink trials panel`). Prints
the task's metrics; writes trials.json (per-trial rows) and trials.png in `--out`.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

from common.cli import CommandLine
from common.errors import UserError

# what each test needs running (no prosthesis; the hand tracker only where gestures are scored)
SERVICES = {
    "fitts": "recorder,robot,arm_tracker,acquisition,trials",
    "tac": "recorder,robot,arm_tracker,acquisition,trials",
    "motion": "recorder,robot,arm_tracker,hand_tracker,acquisition,trials",
    "bbt": "recorder,robot,arm_tracker,hand_tracker,acquisition,trials",
}
BBT_SCALE = 3.0  # the box fitted to this hand (docs/algorithms.md, Box and Block Test)


def register(cli: CommandLine) -> None:
    for task, text in (("fitts", "Fitts' law on the robot's elbow: throughput, completion, overshoots"),
                       ("tac", "Target Achievement Control: reach a 3-joint posture and dwell"),
                       ("motion", "the Motion Test: selection and completion time of cued gestures"),
                       ("bbt", "the Box and Block Test (a box fitted to this hand): blocks carried in 60 s")):  # fmt: skip
        p = cli.add(task, cmd_eval, f"{text} (live system; JSON + PNG)", parent=cli.eval)
        p.set_defaults(task=task)
        p.add_argument("--duration", type=float, default=85.0 if task == "bbt" else 45.0,
                       help="seconds of the whole run (~16 s are warm-up)")  # fmt: skip
        if task == "bbt":
            p.add_argument("--box-scale", type=float, default=BBT_SCALE,
                           help="the box's footprint × this (1: the standard box, which this hand cannot work in)")  # fmt: skip
        p.add_argument("--seed", type=int, default=0, help="the operator's, the trials' and the faults' seed")
        p.add_argument("--source", choices=["closed_loop", "scripted", "lsl"], default="closed_loop",
                       help="who does the test: the closed-loop synthetic operator, or a person through LSL")  # fmt: skip
        p.add_argument("--fault", action="append", default=[], metavar="STREAM:KEY=V,...",
                       help="e.g. arm/joint_target:delay_ms=100 (controller output), robot/state:delay_ms=100 (feedback)")  # fmt: skip
        p.add_argument("--services", default="", help=f"default: {SERVICES[task]}")
        p.add_argument(
            "--out",
            default="",
            help="folder for the run, trials.json and trials.png (default: runs/eval-TASK)",
        )
        p.add_argument(
            "--json", action="store_true", help="print the whole `up` summary with the trials as JSON"
        )
        p.add_argument("--no-progress", action="store_true")

    p = cli.add(
        "trials-panel",
        cmd_panel,
        "a person's display for an online test: target and robot, live, in the terminal",
    )
    p.add_argument("--duration", type=float, default=0.0, help="seconds (0: until Ctrl-C)")
    p.add_argument("--plain", action="store_true", help="one line per update instead of redrawing one line")


def panel_line(target, state) -> str:
    """What a person needs to see: the target, where the robot is, and whether it is inside."""
    if target is None:
        return "waiting for a target on protocol/target ..."
    if target.trial < 0:
        return "rest"
    head = f"{target.task} trial {target.trial}: {target.label}"
    if target.task == "motion":
        seen = state.gesture if state is not None else "?"
        return f"{head}  → do {target.gesture.upper()}   (robot hand: {seen})"
    if state is None:
        return head + "  (no robot/state yet)"
    parts = []
    for j, (goal, tol) in enumerate(zip(target.joint_rad, target.tolerance_rad, strict=True)):
        if tol > 0:
            err = math.degrees(state.joint_rad[j] - goal)
            mark = "IN " if abs(err) <= math.degrees(tol) else ("<<<" if err > 0 else ">>>")
            parts.append(f"q{j} {err:+6.1f}° (±{math.degrees(tol):.1f}) {mark}")
    return f"{head}  " + "  ".join(parts)


def cmd_panel(args: argparse.Namespace) -> int:
    import time

    from common import streams
    from common.bus import Bus, BusConfig
    from common.cli import tree_from
    from common.config import section

    tree = tree_from(args)
    # it reads the test's streams as the live view does (the `view` role: watches, drives nothing)
    with Bus(section(tree, "bus", BusConfig), rig=str(tree.get("rig", "default")), service="view") as bus:
        target = bus.subscribe(streams.TARGET, trace=False, sporadic=True, queue_size=1)
        state = bus.subscribe(streams.ROBOT_STATE, trace=False, queue_size=1)
        end = time.monotonic() + args.duration if args.duration > 0 else math.inf
        last = ""
        try:
            while time.monotonic() < end:
                line = panel_line(target.latest, state.latest)
                if args.plain:
                    if line != last:
                        print(line, flush=True)
                else:
                    print("\r" + line.ljust(100), end="", flush=True)
                last = line
                time.sleep(0.05)
        except KeyboardInterrupt:
            pass
    print()
    return 0


def up_argv(args: argparse.Namespace, run_dir: Path) -> list[str]:
    """The `myolink up` that runs one test."""
    sets = [f'trials.task="{args.task}"', f"trials.seed={args.seed}", f"bus.fault_seed={args.seed}",
            f"acquisition.synthetic.seed={args.seed}", f'up.run_dir="{run_dir}"']  # fmt: skip
    if args.source == "lsl":
        sets.append('acquisition.source="lsl"')
    else:
        sets.append(f'acquisition.synthetic.operator="{args.source}"')
        follow = "bbt" if args.task == "bbt" else "targets"  # the test's, not the scenario's
        sets.append(f'acquisition.synthetic.closed_loop.follow="{follow}"')
    if args.task == "bbt":  # one box for the robot, the operator and the count; nobody puts blocks back
        scale = args.box_scale
        sets += ['robot.scene="box_and_blocks"', "robot.lab_assistant=false", f"robot.bbt_scale={scale}",
                 f"trials.bbt.scale={scale}", f"acquisition.synthetic.closed_loop.bbt.bbt_scale={scale}"]  # fmt: skip
    argv = [sys.executable, "-m", "common.cli", "up", "--json", "--no-floor", "--duration", str(args.duration),
            "--services", args.services or SERVICES[args.task]]  # fmt: skip
    if args.no_progress:
        argv.append("--no-progress")
    for flag in ("config", "rig", "mode"):
        if getattr(args, flag, None):
            argv += [f"--{flag}", getattr(args, flag)]
    for s in [*sets, *args.set]:
        argv += ["--set", s]
    for f in args.fault:
        argv += ["--fault", f]
    return argv


def cmd_eval(args: argparse.Namespace) -> int:
    if args.duration <= 0:
        raise UserError("--duration must be positive")
    if args.task == "bbt":
        from common.world.blocks import box_for_scale

        try:
            box_for_scale(args.box_scale)
        except ValueError as e:
            raise UserError(f"--box-scale: {e}") from None
    out = Path(args.out or f"runs/eval-{args.task}")
    out.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        up_argv(args, out.resolve()), capture_output=True, text=True, timeout=args.duration + 240
    )
    if not done.stdout.strip():
        raise UserError(f"the run failed: {done.stderr.strip()[-800:]}")
    summary = json.loads(done.stdout)
    trials = summary.get("trials")
    if not trials:
        raise UserError(f"the run left no trials (see {out}/logs/trials.log)")
    trials["plots"] = [(plot_bbt if args.task == "bbt" else plot)(trials, out / "trials.png")]
    (out / "trials.json").write_text(json.dumps(trials, indent=2))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(json.dumps(trials["metrics"], indent=2))
        print(f"per-trial rows: {out / 'trials.json'}; plot: {trials['plots'][0]}")
    return 0 if done.returncode == 0 else 1


def report(summary: dict) -> dict[str, Any]:
    """The trials' file of this run, if the trials service ran."""
    run_dir = summary.get("run_dir")
    path = Path(run_dir) / "trials.json" if run_dir else None
    if "trials" not in summary.get("services", {}) or path is None or not path.exists():
        return {}
    return {"trials": json.loads(path.read_text())}


def summary_lines(summary: dict) -> list[str]:
    t = summary.get("trials")
    if not t:
        return []
    m = t["metrics"]
    parts = [f"{k} {v}" for k, v in m.items() if not isinstance(v, dict)]
    return [f"  trials ({t['task']}): " + ", ".join(parts)]


def plot_bbt(trials: dict, path: Path) -> str:
    """Per carry: grasp and transport time, and where it landed (counted, dropped, in flight)."""
    from common.plots import figure, save

    rows, m = trials["rows"], trials["metrics"]
    fig, axes = figure(1, 2, size=(11, 4))
    ax = axes[0][0]
    colour = ["tab:green" if r["counted"] else ("tab:red" if r["dropped"] else "tab:gray") for r in rows]
    ax.bar(range(len(rows)), [r["grasp_s"] or 0.0 for r in rows], color="tab:blue", label="grasp")
    ax.bar(range(len(rows)), [r["transport_s"] or 0.0 for r in rows], bottom=[r["grasp_s"] or 0.0 for r in rows],
           color=colour, label="transport (green: counted, red: dropped, grey: not landed)")  # fmt: skip
    ax.set_xlabel("lift")
    ax.set_ylabel("s")
    ax.legend(fontsize=7)
    ax.set_title(
        f"box and blocks (scale {m.get('box_scale')}): {m.get('blocks', 0)} blocks in {m.get('duration_s')} s"
    )
    ax = axes[0][1]
    ax.plot([r["lift_s"] for r in rows], range(1, len(rows) + 1), "o-", label="lifts")
    landed = sorted(r["landed_s"] for r in rows if r["counted"])
    ax.step(landed, range(1, len(landed) + 1), where="post", label="counted landings")
    ax.set_xlabel("s from the cue")
    ax.set_ylabel("cumulative")
    ax.legend(fontsize=8)
    return str(save(fig, path))


def plot(trials: dict, path: Path) -> str:
    """Per-trial times (and for Fitts, MT against ID with the fitted line)."""
    import numpy as np

    from common.plots import figure, save

    rows = [r for r in trials["rows"] if not r.get("unfinished")]
    fig, axes = figure(1, 2, size=(11, 4))
    ax = axes[0][0]
    done = [r for r in rows if r["completed"]]
    if trials["task"] == "fitts" and done:
        ids = np.array([r["id_bits"] for r in done])
        mts = np.array([r["movement_time_s"] for r in done])
        ax.plot(ids, mts, "o")
        reg = trials["metrics"].get("regression")
        if reg:
            xs = np.linspace(ids.min(), ids.max(), 10)
            ax.plot(
                xs,
                reg["a_s"] + reg["b_s_per_bit"] * xs,
                "-",
                label=f"MT = {reg['a_s']:.2f} + {reg['b_s_per_bit']:.2f}·ID (r {reg['r']:.2f})",
            )
            ax.legend(fontsize=8)
        ax.set_xlabel("ID (bits)")
        ax.set_ylabel("movement time (s)")
    else:
        key = "selection_time_s" if trials["task"] == "motion" else "movement_time_s"
        ax.bar([r["trial"] for r in rows], [r.get(key) or 0.0 for r in rows],
               color=["tab:blue" if r["completed"] else "tab:red" for r in rows])  # fmt: skip
        ax.set_xlabel("trial (red: not completed)")
        ax.set_ylabel(key.replace("_", " "))
    m = trials["metrics"]
    ax.set_title(f"{trials['task']}: {m['completed']}/{m['trials']} completed")
    ax = axes[0][1]
    ax.bar([r["trial"] for r in rows], [r.get("completion_time_s") or 0.0 for r in rows],
           color=["tab:green" if r["completed"] else "tab:red" for r in rows])  # fmt: skip
    ax.set_xlabel("trial")
    ax.set_ylabel("completion time (s)")
    ax.set_title("per trial")
    return str(save(fig, path))
