"""The robot's commands (`bench robot`, `render`) and its part of the `myolink up` summary."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common.cli import CommandLine
from common.errors import UserError

OUTCOME_GAUGES = ("grasped", "lifted_m", "held_s", "dropped", "released_on_pedestal", "pinch_held_s",
                  "cube_dropped", "held_sim_s", "pinch_held_sim_s")  # fmt: skip
FLAGS = ("grasped", "dropped", "released_on_pedestal", "cube_dropped")


def register(cli: CommandLine) -> None:
    p = cli.bench.add_parser("robot", help="robot simulation + control per 1 ms of simulated time")
    p.add_argument("--n", type=int, default=0, help="stop after N ms (default: the whole scenario)")
    p.add_argument(
        "--steps-per-wake",
        type=int,
        default=None,
        help="physics steps per wake-up of the loop (default: the robot's config; 1 = a 1 kHz Python loop)",
    )
    p.add_argument("--target-noise-deg", type=float, default=0.0, help="white noise on each joint target")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--replay",
        metavar="RECORDING",
        help="instead: replay a recording's commands into the robot, tracing contacts",
    )
    p.add_argument(
        "--trace",
        default=None,
        help="with --replay: also write per-step contact forces per finger link (CSV; ~5× slower)",
    )
    p.add_argument("--until", type=float, default=0.0, help="with --replay: stop this many seconds in")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_robot)

    p = cli.bench.add_parser(
        "bbt-reach", help="can the hand carry a Box and Block Test block: contacts along each carry"
    )
    p.add_argument(
        "--yaw-deg", type=float, default=0.0, help="the palm turned about the vertical from the pinch's"
    )
    p.add_argument("--box-scale", type=float, default=1.0,
                   help="the box's footprint × this (1: the standard box; else the variant fitted to this hand)")  # fmt: skip
    p.add_argument("--find-scale", default="", metavar="S1,S2,...",
                   help="instead: the smallest of these scales at which every carry is clear of the box")  # fmt: skip
    p.add_argument("--drive", action="store_true",
                   help="also drive the simulator through every carry by reference (no operator): what lands")  # fmt: skip
    p.add_argument("--json", action="store_true", help="every block's waypoints and contacts")
    p.set_defaults(func=cmd_bench_bbt_reach)

    p = cli.top.add_parser("render", help="PNG frames of a recording's robot states (headless)")
    p.add_argument("file")
    p.add_argument("--out", help="folder for the frames (default: FILE_frames)")
    p.add_argument("--every", type=float, default=0.5, help="seconds between frames")
    p.set_defaults(func=cmd_render)


def report(summary: dict) -> dict:
    """The task outcome (the robot's own gauges) and, from the recording, tracking, force and
    latency. On a multi-host run the host with the recorder reports the recording's part."""
    out: dict = {}
    robot = summary["services"].get("robot")
    if robot is not None:
        gauges = robot["gauges"]
        out["outcome"] = {
            k: bool(gauges.get(k)) if k in FLAGS else gauges.get(k, 0.0) for k in OUTCOME_GAUGES
        }
        out["loop"] = loop_report(robot["counters"], summary.get("loop_floor"))
    if summary.get("recording"):
        from services.robot.report import task_report

        out.update(task_report(summary["recording"]))
    return out


def loop_report(counters: dict, floor: dict | None) -> dict:
    """The robot loop's overruns against the machine's floor measured by `up` before the start."""
    ticks = counters.get("ticks", 0)
    return {
        "overruns": counters.get("overruns", 0),
        "ticks": ticks,
        "overrun_rate": round(counters.get("overruns", 0) / ticks, 5) if ticks else None,
        "floor_overrun_rate": floor["overrun_rate"] if floor else None,
        "note": "floor: `myolink bench loop` at the robot's tick rate (rate_hz / steps_per_wake), "
        "fixed busy work, run by `up` before the services start; ticks and overruns are the robot loop's",
    }


def summary_lines(summary: dict) -> list[str]:
    lines = []
    if summary.get("outcome"):
        o = summary["outcome"]
        lines.append(f"  outcome: grasped {o['grasped']}, lifted {o['lifted_m'] * 100:.1f} cm, held {o['held_s']:.1f} s, "
                     f"dropped {o['dropped']}, back on its pedestal {o['released_on_pedestal']}; "
                     f"cube pinched {o['pinch_held_s']:.1f} s, dropped {o['cube_dropped']}")  # fmt: skip
    cycles = summary.get("cycles") or []
    for c in cycles if len(cycles) > 1 else []:
        lines.append(f"  cycle {c['cycle']}{'' if c['complete'] else ' (cut short)'}: grasped {c['grasped']}, "
                     f"lifted {c['lifted_m'] * 100:.1f} cm, held {c['held_s']:.1f} s, dropped {c['dropped']}, "
                     f"back on its pedestal {c['released_on_pedestal']}; cube pinched {c['pinch_held_s']:.1f} s, "
                     f"dropped {c['cube_dropped']}; objects put back {c['objects_reset']}"
                     + (f"; force peak {c['peak_ratio']:.2f} × the command" if c.get("peak_ratio") is not None else "")
                     + (f", hold RMSE {c['hold_rmse_pct']:.1f} %" if c.get("hold_rmse_pct") is not None else ""))  # fmt: skip
    if (summary.get("tracking") or {}).get("joint_rmse_deg"):
        t = summary["tracking"]
        rmse = t["joint_rmse_deg"]["mean"]
        lines.append(
            f"  joint tracking RMSE {rmse:.2f}° once engaged ({t['engage_s']:.1f} s to reach the operator; "
            f"{t['joint_rmse_with_engage_deg']['mean']:.2f}° with that move)"
            if rmse is not None
            else "  joint tracking: the arm never reached the operator"
        )
    if summary.get("force"):
        f = summary["force"]
        lines.append(
            f"  grasp force RMSE {f['rmse_n']:.2f} N (desired vs true {f['desired_vs_truth_rmse_n']:.2f} N)"
        )
        if f.get("hold_rmse_pct") is not None:
            lines.append(f"  grasp force vs desired: hold RMSE {f['hold_rmse_pct']:.1f} % of the mean desired, "
                         f"peak {f['peak_ratio']:.2f} × the peak command")  # fmt: skip
    loop = summary.get("loop", {})
    if loop.get("overrun_rate") is not None:
        floor = loop["floor_overrun_rate"]
        lines.append(f"  robot loop overruns {loop['overrun_rate'] * 100:.2f} % of {loop['ticks']} ticks"
                     + (f" (floor {floor * 100:.2f} %)" if floor is not None else ""))  # fmt: skip
    lat = summary.get("latency", {})
    if lat.get("end_to_end_ms", {}).get("n"):
        e, m = lat["end_to_end_ms"], lat["motion_to_joint_ms"]
        lines.append(f"  latency: sEMG → finger p50 {e['p50']:.1f} ms (p99 {e['p99']:.1f}), "
                     f"IMU → joint p50 {m.get('p50', 0):.1f} ms")  # fmt: skip
        lines.append(f"  clocks: {lat['clock']}")
    return lines


def cmd_bench_robot(args: argparse.Namespace) -> int:
    from services.robot.bench import bench_robot, replay_trace

    if args.replay:
        result = replay_trace(args.replay, args.trace, args.until)
        if args.json:
            print(json.dumps(result, indent=2))
            return 0
        print(f"replayed {result['steps_traced']} grasping wake-ups" + (f", traced to {args.trace}" if args.trace else "")
              + f": power-grasp peak {result['power_peak_n']:.1f} N at {result['power_peak_t_s']:.3f} s"
              + (f" ({result['peak_link']})" if result["peak_link"] else "")
              + f", peak desired {result['power_peak_desired_n']:.1f} N")  # fmt: skip
        for c in result["cycles"]:
            hold = "–" if c["hold_rmse_pct"] is None else f"{c['hold_rmse_pct']:.2f} %"
            peak = "–" if c["peak_ratio"] is None else f"{c['peak_ratio']:.2f}"
            print(f"  cycle {c['cycle']}{'' if c['complete'] else ' (cut short)'}: peak {peak} × the peak command "
                  f"(every wake-up: {c['step_peak_n']} N at {c['step_peak_t_s']} s), hold RMSE {hold}; "
                  f"held {c['held_s']:.1f} s, back on its pedestal {c['released_on_pedestal']}, "
                  f"pinched {c['pinch_held_s']:.1f} s, cube dropped {c['cube_dropped']}")  # fmt: skip
        return 0
    result = bench_robot(args.n, args.target_noise_deg, args.seed, args.steps_per_wake)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    s = result["step_plus_control"]
    print(f"step + control p50 {s['p50_us']:.0f} µs  p99 {s['p99_us']:.0f} µs  (real-time factor "
          f"{s['real_time_factor_p50']}; mujoco p50 {result['mujoco_step']['p50_us']:.0f} µs, "
          f"our control p50 {result['control_p50_us']:.0f} µs)")  # fmt: skip
    peaks = result["grasp"]["peak_grasp_force_n"]
    for name, p in result["per_phase"].items():
        print(f"  {name:<16} p50 {p['p50_us']:6.0f} µs  p99 {p['p99_us']:6.0f} µs  ({p['ticks']} ticks)"
              f"  peak grasp force {peaks[name]:5.1f} N")  # fmt: skip
    print(
        f"lifted {result['grasp']['lifted_m'] * 100:.1f} cm, crush guard trips {result['grasp']['crush_guard_trips']}"
    )
    return 0


def cmd_bench_bbt_reach(args: argparse.Namespace) -> int:
    from common.world.blocks import box_for_scale
    from services.robot.bbt_reach import clearance, drive_carries, find_scale, step_cost

    if args.find_scale:
        try:
            scales = sorted(float(v) for v in args.find_scale.split(","))
            box_for_scale(scales[-1]), box_for_scale(scales[0])
        except ValueError as e:
            raise UserError(f"--find-scale {args.find_scale!r}: {e}") from None
        result = find_scale(scales, args.yaw_deg)
        if args.json:
            print(json.dumps(result, indent=2))
            return 0
        for row in result["scales"]:
            print(f"scale {row['scale']:.2f}: {row['clear_of_box_blocks']}/{row['blocks']} carries clear of the box, "
                  f"{row['clear_blocks']} of the other blocks too, {row['reached_blocks']} reached "
                  f"(IK ≤ {row['ik_position_error_mm_max']} mm, {row['ik_orientation_error_deg_max']}°)")  # fmt: skip
        print(f"smallest scale with every carry clear of the box: {result['smallest_clear_scale']}")
        return 0
    try:
        box = box_for_scale(args.box_scale)
    except ValueError as e:
        raise UserError(f"--box-scale: {e}") from None
    result = clearance(args.yaw_deg, box=box) | {"step_us": step_cost(box)}
    if args.drive:
        result["driven"] = drive_carries(box)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(
        f"box scale {box.scale:g}, palm yaw {args.yaw_deg:+.0f}°: {result['clear_blocks']}/{len(result['blocks'])} "
        f"blocks with a clear carry, {result['clear_of_box_blocks']} clear of the box and table"
    )
    for b in result["blocks"]:
        first = next((s for s in b["steps"] if s["contacts"]), None)
        if first is not None:
            where = f"at '{first['waypoint']}': {', '.join(first['contacts'])}"
        else:
            where = "clear" if b["reached"] else "no contact, but a waypoint is out of reach with this palm"
        print(f"  {b['block']:7s} {where}")
    print("physics step, CPU µs per 1 ms (best of 2, alternated): "
          + ", ".join(f"{k} {v}" for k, v in result["step_us"].items()))  # fmt: skip
    if args.drive:
        d = result["driven"]
        print(f"driven by reference: {d['landed_far']}/{len(d['blocks'])} landed in the far compartment")
        for r in d["blocks"]:
            print(f"  {r['block']:7s} {'far' if r['landed_far'] else 'not far'}, lifted {r['lifted_m'] * 100:.1f} cm, "
                  f"peak touch {r['peak_touch_n']} N, arm lag {r['arm_lag_rad']} rad")  # fmt: skip
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from services.robot.render import render_recording

    out = args.out or str(Path(args.file).with_suffix("")) + "_frames"
    frames = render_recording(args.file, out, every_s=args.every)
    print(f"wrote {len(frames)} frames to {out}")
    return 0
