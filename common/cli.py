"""The `myolink` command: the backbone's verbs, and the verbs each service ships.

Every subcommand shares the zenoh flags of zenoh-python's examples. A service's own verbs (eval,
bench, train, render, ...) live in its `cli.py`, found through the registry (common/registry.py):
this module imports no service. Heavy modules (scipy, matplotlib, mujoco, torch) are imported
inside the subcommand that needs them, so `myolink --help` stays fast.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from common.config import DEFAULT_SYSTEM_CONFIG, ConfigError, fill_run_dir, load_tree
from common.errors import UserError


def add_bus_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("configuration and zenoh")
    g.add_argument("--config", "-c", help="TOML config file (system file with one section per service)")
    g.add_argument(
        "--rig", help="rig name: the <rig> in myolink/<rig>/... (default from config or 'default')"
    )
    g.add_argument("--mode", choices=["peer", "client", "router"], help="zenoh session mode")
    g.add_argument("--connect", "-e", action="append", default=[], help="zenoh endpoint to connect to")
    g.add_argument("--listen", "-l", action="append", default=[], help="zenoh endpoint to listen on")
    g.add_argument(
        "--set", "-s", action="append", default=[], metavar="PATH=VALUE", help="override a config value"
    )
    g.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING")


def overrides_from(args: argparse.Namespace) -> list[str]:
    out = list(args.set)
    if args.rig:
        out.append(f'rig="{args.rig}"')
    if args.mode:
        out.append(f'bus.mode="{args.mode}"')
    if args.connect:
        out.append("bus.connect=" + json.dumps(args.connect))
    if args.listen:
        out.append("bus.listen=" + json.dumps(args.listen))
    return out


def tree_from(args: argparse.Namespace, extra: list[str] = ()) -> dict:
    """The merged config: --config (default: the built-in embedded system), then --set."""
    return load_tree(args.config or DEFAULT_SYSTEM_CONFIG, [*overrides_from(args), *extra])


def stop_after(seconds: float) -> None:
    """End a `run` after `seconds` by raising SIGTERM in this process (the normal shutdown path)."""
    import os
    import signal

    if seconds > 0:
        threading.Timer(seconds, lambda: os.kill(os.getpid(), signal.SIGTERM)).start()


# -- subcommands -------------------------------------------------------------------------------------
def cmd_run(args: argparse.Namespace) -> int:
    from common.registry import load_service
    from common.service import run_service

    cls = load_service(args.service)
    tree = fill_run_dir(tree_from(args))
    stop_after(args.duration)
    run_service(cls, tree, source=args.config or DEFAULT_SYSTEM_CONFIG)
    return 0


def run_as(args: argparse.Namespace, service: str, overrides: list[str]) -> int:
    """`myolink run SERVICE` with a verb's own overrides (record, replay, view)."""
    args.service = service
    args.set = [*args.set, *overrides]
    return cmd_run(args)


def cmd_study(args: argparse.Namespace) -> int:
    from common.study import run_study

    extra = [x for o in args.set for x in ("--set", o)] + [x for f in args.fault for x in ("--fault", f)]
    if args.config:
        extra += ["--config", args.config]
    if args.services:
        extra += ["--services", args.services]
    result = run_study(args.sweep, args.duration, Path(args.out), extra, progress=not args.no_progress,
                       repeat=args.repeat, grid=args.grid, jobs=args.jobs, seed0=args.seed, task=args.task)  # fmt: skip
    return print_study(args, result, "study.md")


def print_study(args: argparse.Namespace, result: dict, table: str) -> int:
    """A study's result: the JSON with --json, else its Markdown table and where the plots are."""
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print((Path(args.out) / table).read_text())
        print(f"plots: {', '.join(result['plots'])}")
    return 0


def cmd_study_scale(args: argparse.Namespace) -> int:
    from common.scale import Limits, parse_rig_counts, run_scale

    extra = [x for o in args.set for x in ("--set", o)]
    if args.config:
        extra += ["--config", args.config]
    given = {"max_loss_frac": None if args.max_loss_pct is None else args.max_loss_pct / 100,
             "max_p50_ms": args.max_p50_ms, "max_p99_ms": args.max_p99_ms, "max_cpu_frac": args.max_cpu_frac}  # fmt: skip
    limits = Limits(**{k: v for k, v in given.items() if v is not None})  # the rest: Limits' defaults
    result = run_scale(parse_rig_counts(args.rigs), args.window, Path(args.out), extra, limits,
                       progress=not args.no_progress, settle_s=args.settle, start_timeout_s=args.start_timeout,
                       secure=args.secure)  # fmt: skip
    return print_study(args, result, "scale.md")


def cmd_netem_proxy(args: argparse.Namespace) -> int:
    import asyncio

    from common.netem import DelayProxy

    def addr(text: str) -> tuple[str, int]:
        host, _, port = text.rpartition(":")
        return host, int(port)

    proxy = DelayProxy(addr(args.listen), addr(args.to), args.delay_ms, args.jitter_ms, seed=args.seed)
    if args.duration:
        stop_after(args.duration)
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(proxy.serve())
    return 0


def cmd_up(args: argparse.Namespace) -> int:
    from common.run_report import add_service_reports
    from common.supervisor import run_up

    config = args.config or DEFAULT_SYSTEM_CONFIG
    args.config = config
    overrides = overrides_from(args)
    if args.services:
        overrides.append("up.services=" + json.dumps(args.services.split(",")))
    if args.no_floor:
        overrides.append("up.floor_s=0")
    scenario = None
    faults = []
    if args.scenario:
        from common.fault_scenario import load

        scenario = load(args.scenario)
        faults += scenario.faults
    if args.fault:
        from common.faults import parse_fault

        try:
            faults += [parse_fault(f) for f in args.fault]
        except ValueError as e:
            raise UserError(str(e)) from None
    if faults:
        overrides.append(f"bus.faults={faults_toml(faults)}")
    tree = load_tree(config, overrides)
    summary = run_up(
        tree,
        config,
        overrides,
        duration_s=args.duration or (scenario.duration_s if scenario else 0.0),
        events_path=args.events,
        progress=not args.no_progress,
        process_faults=scenario.process if scenario else [],
    )
    add_service_reports(summary)  # each service's own figures
    if scenario is not None:
        from common.fault_scenario import check

        summary["scenario"] = {"file": args.scenario, "description": scenario.description}
        summary["expectations"] = check(scenario.expect, summary)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_up_summary(summary)
    if scenario is not None:  # a fault run is judged by its expectations (its kills are intended)
        return 0 if all(e["ok"] for e in summary["expectations"].values()) else 1
    failed = [n for n, s in summary["services"].items() if any(rc not in (0, -15) for rc in s["exit_codes"])]
    return 1 if failed else 0


def faults_toml(faults: list) -> str:
    """FaultSpecs as a TOML inline array, for a --set override that every child receives."""
    import msgspec

    tables = ["{" + ", ".join(f"{k} = {json.dumps(v)}" for k, v in msgspec.to_builtins(f).items()) + "}"
              for f in faults]  # fmt: skip
    return "[" + ", ".join(tables) + "]"


def print_up_summary(summary: dict) -> None:
    where = (
        f"files in {summary['run_dir']}" if "run_dir" in summary else f"recorded in {summary['recording']}"
    )
    print(f"rig {summary['rig']}: ran {summary['duration_s']:.1f} s, {where}")
    for name, s in summary["services"].items():
        c = s["counters"]
        print(
            f"  {name:<14} {s['status']:<9} restarts {s.get('restarts', '?')}  published {c.get('published', 0):>8}"
            f"  received {c.get('received', 0):>8}  rejected {sum(v for k, v in c.items() if k.startswith('rejected')):>5}"
            f"  overruns {c.get('overruns', 0)}"
            + (f"  cpu {s['cpu_pct']:.0f} %" if s.get("cpu_pct") is not None else "")
        )
    if summary.get("cpu"):
        cpu = summary["cpu"]
        print(f"  cpu: {cpu['total_pct']:.0f} % of one core in all ({cpu['services_pct']:.0f} % the services, "
              f"{cpu['supervisor_pct']:.0f} % the supervisor and hub; {cpu['cores']} cores)")  # fmt: skip
    from common.registry import command_modules

    for module in command_modules().values():
        for line in module.summary_lines(summary) if hasattr(module, "summary_lines") else []:
            print(line)
    if summary.get("loop_floor"):
        f = summary["loop_floor"]
        print(f"  loop floor (bench loop, {f['seconds']:.0f} s before the start): overruns "
              f"{f['overrun_rate'] * 100:.2f} % of {f['ticks']} ticks")  # fmt: skip
    if summary.get("recording"):
        print(f"  recording: {summary['recording']}  (myolink latency {summary['recording']})")
    for name, e in summary.get("expectations", {}).items():
        print(f"  {'ok  ' if e['ok'] else 'FAIL'} {name}: expected {e['expected']}, got {e['actual']}")


def cmd_mcap_verify(args: argparse.Namespace) -> int:
    import dataclasses

    from common.mcap_io import verify

    rep = verify(args.file)
    if args.json:
        print(json.dumps(dataclasses.asdict(rep) | {"lost": rep.lost}, indent=2))
    else:
        state = "complete" if rep.complete else f"INCOMPLETE ({rep.error})"
        print(f"{rep.path}: {rep.messages} messages, {len(rep.channels)} channels, {state}, lost {rep.lost}")
        for key, st in sorted(rep.channels.items()):
            print(
                f"  {key:<48} {st.count:>8}  seq {st.first_seq}..{st.last_seq}  lost {st.lost}  dup {st.duplicates}"
            )
    return 0 if rep.complete and rep.lost == 0 else 1


def cmd_report(args: argparse.Namespace) -> int:
    """The `up` summary of a recorded run, from the recording alone (compose, several hosts)."""
    from common.run_report import summary_of_recording

    summary = summary_of_recording(args.file)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print_up_summary(summary)
    return 0


def cmd_latency(args: argparse.Namespace) -> int:
    from common.latency import analyse, format_table, save_histogram

    result = analyse(args.file)
    png = Path(args.plot) if args.plot else Path(args.file).with_suffix(".latency.png")
    save_histogram(result, png)
    result["plot"] = str(png)
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


TRANSPORTS = ("tcp", "zenoh", "zenoh_fifo", "zenoh_ring", "zenoh_poll", "zenoh_shm", "bus")


def cmd_bench_transport(args: argparse.Namespace) -> int:
    from common.bench.transport import run_transport_bench

    if args.channels:
        from common.bench.transport import run_payload_scaling

        result = run_payload_scaling([int(c) for c in args.channels.split(",")], n=args.n, rate_hz=args.rate)
        if args.json:
            print(json.dumps(result, indent=2))
            return 0
        print("channels  bytes   " + "  ".join(f"{k:>10}" for k in TRANSPORTS) + "   (p50 µs)")
        for c, r in result["sizes"].items():
            cells = "  ".join(
                f"{r[k]['p50_us']:10.1f}" if r.get(k, {}).get("p50_us") else f"{'-':>10}" for k in TRANSPORTS
            )
            print(f"{c:>8} {r['payload_bytes']:6d}   {cells}")
        return 0
    result = run_transport_bench(n=args.n, rate_hz=args.rate, shape=args.payload, warmup=args.warmup)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for name in TRANSPORTS:
            r = result[name]
            if not r.get("n"):
                print(f"{name:<11} {r.get('note', 'no round trips')}")
                continue
            print(
                f"{name:<11} p50 {r['p50_us']:8.1f} µs  p90 {r['p90_us']:8.1f}  p99 {r['p99_us']:8.1f}  n {r['n']} lost {r['lost']}"
            )
        print(
            f"bus/zenoh p50 {result['ratio_bus_vs_zenoh_p50']:.3f}   bus/tcp p50 {result['ratio_bus_vs_tcp_p50']:.3f}   "
            f"bus/zenoh at its best: p50 {result['ratio_bus_vs_zenoh_best_p50']:.3f} "
            f"({result['zenoh_fastest_style']['p50']}), p99 {result['ratio_bus_vs_zenoh_best_p99']:.3f} "
            f"({result['zenoh_fastest_style']['p99']})"
        )
    return 0


def cmd_bench_hot_path(args: argparse.Namespace) -> int:
    from common.bench.hot_path import round_trip_steps, run_hot_path_bench

    if args.cold_calls < 1:
        print("bench hot-path: --cold-calls must be at least 1", file=sys.stderr)
        return 2
    result = run_hot_path_bench(tuple(int(c) for c in args.channels.split(",")))
    result["round_trip"] = round_trip_steps(calls=args.cold_calls)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    rt = result["round_trip"]
    print(
        f"bench transport's round trip, one side each ({rt['message']}, {rt['payload_bytes']} bytes), µs per call:"
    )
    print(f"  {'step':<26} {'warm':>8} {'cold':>8}")
    for k, v in rt["steps"].items():
        print(f"  {k:<26} {v['warm_us']:8.2f} {v['cold_us']:8.2f}")
    for c, steps in result["sizes"].items():
        print(
            f"{c} channels × {result['samples_per_block']} samples ({steps['payload_bytes']} bytes), µs per call:"
        )
        for k, v in steps.items():
            if k != "payload_bytes":
                print(f"  {k:<22} {v:8.2f}")
    return 0


def cmd_bench_router(args: argparse.Namespace) -> int:
    from common.bench.router import run_router_bench

    result = run_router_bench(args.rate, args.seconds, args.pairs)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for w in result["windows"]:
            print(
                f"audit {'on ' if w['audit'] else 'off'}  {w['sent_per_s']} msg/s  router CPU {w['router_cpu_pct']:.1f} %"
            )
        med = result["router_cpu_pct_median"]
        print(f"median router CPU: {med['plain']:.1f} % plain, {med['audit']:.1f} % with --audit "
              f"(× {result['ratio_audit_vs_plain']})")  # fmt: skip
    return 0


def cmd_bench_loop(args: argparse.Namespace) -> int:
    from common.bench.loop import run_loop_bench

    result = run_loop_bench(
        args.rate, args.work_us, args.seconds, args.realtime_priority, args.slice_us, args.timer_slack_us
    )
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        late = result["wake_late"]
        print(f"{result['rate_hz']:.0f} Hz, {result['work_us']:.0f} µs of work a tick: overruns "
              f"{result['overrun_rate'] * 100:.2f} % of {result['ticks']} ticks; wake-up late p50 "
              f"{late['p50_us']:.0f} µs, p99 {late['p99_us']:.0f} µs, max {late['max_us']:.0f} µs")  # fmt: skip
    return 0


def cmd_ctl(args: argparse.Namespace) -> int:
    from common.bus import Bus, BusConfig
    from common.config import section

    tree = tree_from(args)
    request = json.loads(args.request) if args.request else {}
    with Bus(section(tree, "bus", BusConfig), rig=str(tree.get("rig", "default")), service="ctl") as bus:
        answers = bus.ask(args.service, args.verb, request, timeout_s=args.timeout)
    print(json.dumps(answers, indent=2))
    return 0 if answers and not any("error" in a for a in answers) else 1


def cmd_health(args: argparse.Namespace) -> int:
    """Exit 0 when the network takes our credentials (and SERVICE answers its status): for
    container healthchecks. It authenticates as SERVICE itself, or as `ctl` without one."""
    from common.bus import Bus, BusConfig
    from common.config import section

    tree = tree_from(args)
    with Bus(
        section(tree, "bus", BusConfig), rig=str(tree.get("rig", "default")), service=args.service or "ctl"
    ) as bus:
        if not args.service:
            print("connected")
            return 0
        answers = bus.ask(args.service, "status", timeout_s=args.timeout)
    status = answers[0].get("status", "error") if answers else "no answer"
    print(status)
    return 0 if status in ("ok", "degraded") else 1


def cmd_router(args: argparse.Namespace) -> int:
    from common.router import router_config, run_router

    conf = router_config(
        args.config, args.listen, args.credentials, mtls=not args.no_mtls, acl=not args.no_acl, rig=args.rig
    )
    if args.duration:
        stop_after(args.duration)
    run_router(conf, audit_period_s=args.audit_period if args.audit else 0.0)
    return 0


def cmd_security_init(args: argparse.Namespace) -> int:
    from common.security import init_credentials, parse_rigs

    users = args.users.split(",") if args.users else None
    rigs = parse_rigs(args.rigs) if args.rigs else None
    result = init_credentials(Path(args.out), args.names.split(","), users, days=args.days, rigs=rigs)
    print(json.dumps(result, indent=2))
    return 0


def cmd_security_bundle(args: argparse.Namespace) -> int:
    from common.security import bundle

    users = args.users.split(",") if args.users else None
    print(
        json.dumps(
            {"dir": args.out, "files": bundle(Path(args.credentials), Path(args.out), users, args.router)},
            indent=2,
        )
    )
    return 0


def cmd_security_acl(args: argparse.Namespace) -> int:
    from common.security import router_json5

    text = router_json5(args.rig)
    if args.write:
        Path(args.write).write_text(text)
    else:
        print(text)
    return 0


def cmd_services(_args: argparse.Namespace) -> int:
    from common.registry import service_names

    for name in service_names():
        print(name)
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from common.validate import validate

    trees = [load_tree(path, overrides_from(args)) for path in (args.config or [DEFAULT_SYSTEM_CONFIG])]
    report = validate(trees)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for line in report["lines"]:
            print(line)
    if report["errors"]:
        print(f"myolink: {len(report['errors'])} problem(s): {report['errors'][0]}", file=sys.stderr)
        return 2
    return 0


def cmd_config_show(args: argparse.Namespace) -> int:
    from common.config import config_path

    if args.merged:
        import msgspec

        print(msgspec.toml.encode(tree_from(args)).decode())
    else:
        print(config_path(args.config or DEFAULT_SYSTEM_CONFIG).read_text(), end="")
    return 0


# -- parser ----------------------------------------------------------------------------------------
@dataclass
class CommandLine:
    """Where a service's `register(cli)` adds its verbs: at the top, or under eval/bench/data."""

    top: argparse._SubParsersAction
    eval: argparse._SubParsersAction
    bench: argparse._SubParsersAction
    data: argparse._SubParsersAction

    def add(self, name: str, func: Callable, help_text: str, parent=None) -> argparse.ArgumentParser:
        """A verb that joins the bus: it gets the shared config and zenoh flags."""
        p = (parent or self.top).add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        add_bus_flags(p)
        return p


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="myolink", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def group(name: str, help_text: str) -> argparse._SubParsersAction:
        return sub.add_parser(name, help=help_text).add_subparsers(dest=name, required=True)

    cli = CommandLine(top=sub, eval=group("eval", "accuracy figures (JSON + PNG)"),
                      bench=group("bench", "benchmarks that print figures"), data=group("data", "datasets"))  # fmt: skip
    add = cli.add

    p = add("run", cmd_run, "run one service")
    p.add_argument("service")
    p.add_argument(
        "--duration", type=float, default=0.0, help="stop after this many seconds (0 = run until signalled)"
    )

    p = add("up", cmd_up, "start the whole system on this machine, one process per service")
    p.add_argument("--duration", type=float, default=0.0, help="seconds to run (0 = until Ctrl-C)")
    p.add_argument("--services", help="comma-separated services to start (default: [up] services)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--events", default="", help="append supervisor events to this JSONL file as they happen")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "--no-floor",
        action="store_true",
        help="skip the 5 s loop bench (this machine's overrun floor) before the services start",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="STREAM:KEY=V,...",
        help="inject a bus fault, e.g. hand/intent:delay_ms=50,jitter_ms=20 (common/faults.py)",
    )
    p.add_argument(
        "--scenario", help="fault scenario file (deploy/faults/*.toml): faults, process faults, expectations"
    )

    mcap = group("mcap", "MCAP file tools")
    p = mcap.add_parser("verify", help="check CRCs, completeness and sequence numbers")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_mcap_verify)

    p = sub.add_parser("report", help="a recorded run's summary, as `up` prints it, from the recording alone")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_report)

    p = sub.add_parser("latency", help="per-hop and end-to-end latency of a recording")
    p.add_argument("file")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", help="histogram PNG (default: FILE.latency.png)")
    p.set_defaults(func=cmd_latency)

    p = cli.bench.add_parser("transport", help="round trip: plain TCP vs bare zenoh vs our bus")
    p.add_argument("--n", type=int, default=5000, help="round trips per transport")
    p.add_argument("--rate", type=float, default=1000.0, help="round trips per second")
    p.add_argument("--payload", default="8x50", help="float32 block shape, e.g. 8x50")
    p.add_argument(
        "--channels",
        help="instead: the payload-size table, sEMG blocks of 50 samples × each channel count (e.g. 8,64,256)",
    )
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_transport)
    p = cli.bench.add_parser("hot-path", help="each step of the bus's send and receive paths, µs per call")
    p.add_argument("--channels", default="8,64,256", help="sEMG channel counts (50 samples a block)")
    p.add_argument("--cold-calls", type=int, default=300,
                   help="single calls per step for the round trip's cold figures (one per ms)")  # fmt: skip
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_hot_path)
    p = cli.bench.add_parser("router", help="the secured router's CPU with and without --audit")
    p.add_argument("--rate", type=float, default=1600.0, help="messages per second through the router")
    p.add_argument("--seconds", type=float, default=10.0, help="per window")
    p.add_argument("--pairs", type=int, default=2, help="plain/audit windows, alternated")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_router)
    p = cli.bench.add_parser(
        "loop", help="this machine's floor for a fixed-rate loop (overruns, wake-up lateness)"
    )
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument(
        "--work-us", type=float, default=100.0, help="busy work per tick (the robot step: ~130 µs)"
    )
    p.add_argument("--seconds", type=float, default=10.0)
    p.add_argument("--realtime-priority", type=int, default=0, help="> 0: SCHED_FIFO (root)")
    p.add_argument("--slice-us", type=float, default=0.0,
                   help="> 0: ask the fair scheduler for this slice (a service's slice_us)")  # fmt: skip
    p.add_argument("--timer-slack-us", type=float, default=0.0, help="> 0: the loop's timer slack")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_loop)

    netem = group("netem", "link faults between hosts (no tc netem here)")
    p = netem.add_parser("proxy", help="a TCP proxy that delays each direction by delay ± jitter, in order")
    p.add_argument("--listen", required=True, metavar="HOST:PORT")
    p.add_argument("--to", required=True, metavar="HOST:PORT")
    p.add_argument("--delay-ms", type=float, default=20.0)
    p.add_argument("--jitter-ms", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=float, default=0.0)
    p.set_defaults(func=cmd_netem_proxy)

    study = group("study", "run the system over a sweep and compare (JSON, Markdown, PNG)")
    p = study.add_parser(
        "latency", help="e.g. --sweep fault.hand/intent.delay_ms=0,100,200,300 or acquisition.block_size=5,20"
    )
    p.add_argument("--sweep", required=True, metavar="PARAM=V1,V2,...")
    p.add_argument(
        "--grid", metavar="PARAM=V1,V2,...", help="a second parameter: every pair of values is a cell"
    )
    p.add_argument(
        "--repeat", type=int, default=1, help="runs per cell, seeds SEED, SEED+1, ... (95 %% CIs from 2)"
    )
    p.add_argument("--seed", type=int, default=0, help="the first seed")
    p.add_argument("--task", choices=["fitts", "tac", "motion", "bbt"],
                   help="run an online test per run (`myolink eval TASK`, closed-loop operator) instead of `up`")  # fmt: skip
    p.add_argument("--jobs", type=int, default=1,
                   help="runs at once (each a whole system: on 2 cores keep 1 for latency figures)")  # fmt: skip
    p.add_argument("--duration", type=float, default=60.0, help="seconds per run (the scenario takes ~66 s)")
    p.add_argument("--out", default="runs/study", help="folder for the runs, study.json, study.md, study.png")
    p.add_argument("--config", "-c", help="system config (default: the built-in embedded system)")
    p.add_argument("--services", help="comma-separated services per run")
    p.add_argument("--set", "-s", action="append", default=[], help="config override for every run")
    p.add_argument("--fault", action="append", default=[], help="a fault injected in every run")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_study)
    p = study.add_parser(
        "scale",
        help="N rigs (sources, trackers, an actuator stand-in) through one router, until it saturates",
    )
    p.add_argument("--rigs", default="1,2,4,8,16,32", help="rig counts in turn; stops at the first saturated")
    p.add_argument("--window", type=float, default=10.0, help="seconds measured per rig count, once all flow")
    p.add_argument(
        "--settle", type=float, default=2.0, help="seconds between all rigs flowing and the window"
    )
    p.add_argument("--start-timeout", type=float,
                   help="seconds for a rig count's rigs to flow before it counts as saturated (default 30 + 6 per rig)")  # fmt: skip
    p.add_argument("--max-loss-pct", type=float, help="saturated above this %% of messages lost (1)")
    p.add_argument("--max-p50-ms", type=float, help="saturated when either path's p50 is above (20)")
    p.add_argument("--max-p99-ms", type=float,
                   help="saturated when either path's p99 is above (100: the robot's joint-target watchdog)")  # fmt: skip
    p.add_argument("--max-cpu-frac", type=float,
                   help="saturated when the study's processes use this share of all cores (0.9)")  # fmt: skip
    p.add_argument("--secure", action="store_true",
                   help="one secured router for all the rigs (TLS, passwords, client certificates, per-rig users)")  # fmt: skip
    p.add_argument("--out", default="runs/scale", help="folder for the runs, scale.json, scale.md, scale.png")
    p.add_argument(
        "--config", "-c", help="system config for the rigs (default: the built-in embedded system)"
    )
    p.add_argument("--set", "-s", action="append", default=[], help="config override for every rig")
    p.add_argument("--json", action="store_true")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_study_scale)

    p = add("ctl", cmd_ctl, "ask a service's control endpoint: myolink ctl SERVICE VERB [JSON]")
    p.add_argument("service")
    p.add_argument("verb")
    p.add_argument("request", nargs="?")
    p.add_argument("--timeout", type=float, default=3.0)

    p = add("health", cmd_health, "exit 0 if the network accepts us and SERVICE answers (healthchecks)")
    p.add_argument("service", nargs="?", help="a service to ask for its status (default: connect only)")
    p.add_argument("--timeout", type=float, default=2.0)

    p = sub.add_parser("router", help="run a zenoh router (TLS, authentication and ACL with --credentials)")
    p.add_argument("--config", "-c", help="zenoh json5 file, e.g. deploy/zenoh/router.json5")
    p.add_argument("--listen", "-l", action="append", default=[], help="endpoint, e.g. tls/0.0.0.0:7447")
    p.add_argument("--credentials", help="folder from `myolink security init` (TLS keys, user dictionary)")
    p.add_argument(
        "--no-mtls", action="store_true", help="do not require client certificates (passwords only)"
    )
    p.add_argument("--no-acl", action="store_true", help="authenticate but do not restrict (debugging only)")
    p.add_argument(
        "--rig",
        help="the rig the access rules are for (default: the config file's rules, rig 'default'); "
        "a,b,...: several rigs, each with its own users (`security init --rigs`)",
    )
    p.add_argument("--duration", type=float, default=0.0)
    p.add_argument("--log-level", default="INFO")
    p.add_argument("--audit", action="store_true",
                   help="log access-control denials and failed logins (rate-limited; costs router CPU)")  # fmt: skip
    p.add_argument(
        "--audit-period", type=float, default=10.0, help="seconds between a refusal's repeat counts"
    )
    p.set_defaults(func=cmd_router)

    sec = group("security", "credentials and access control")
    p = sec.add_parser("init", help="make a CA, the router's certificate and one password per service")
    p.add_argument("--out", required=True, help="folder to create (keep it out of the repository)")
    p.add_argument(
        "--names", default="localhost,127.0.0.1", help="the router's DNS names / IPs, comma-separated"
    )
    p.add_argument("--users", help="comma-separated users (default: every role in common/security.py)")
    p.add_argument("--rigs", help="a,b,...: each service's user on each rig, for one router serving them all "
                   "(`myolink router --rig a,b,...`)")  # fmt: skip
    p.add_argument("--days", type=int, default=365)
    p.set_defaults(func=cmd_security_init)
    p = sec.add_parser(
        "bundle", help="copy one host's share of the credentials (its users', or the router's) to a folder"
    )
    p.add_argument("--credentials", required=True, help="the folder `security init` made")
    p.add_argument(
        "--out", required=True, help="the host's folder (e.g. copied to its /etc/myolink/credentials)"
    )
    p.add_argument("--users", help="the services of that host, comma-separated")
    p.add_argument("--router", action="store_true", help="the router host's share instead")
    p.set_defaults(func=cmd_security_bundle)
    p = sec.add_parser(
        "acl", help="print (or --write) deploy/zenoh/router.json5 from the stream and role tables"
    )
    p.add_argument("--write", help="file to write")
    p.add_argument("--rig", default="default", help="the rig the rules are for")
    p.set_defaults(func=cmd_security_acl)

    p = sub.add_parser("services", help="list the services")
    p.set_defaults(func=cmd_services)

    p = sub.add_parser("validate", help="check configs against the stream table: every input has a writer")
    p.add_argument(
        "--config", "-c", action="append", help="system or host file; repeat for every host of a deployment"
    )
    p.add_argument("--set", "-s", action="append", default=[], metavar="PATH=VALUE")
    p.add_argument("--json", action="store_true")
    for name in ("rig", "mode"):
        p.set_defaults(**{name: None})
    p.set_defaults(connect=[], listen=[], func=cmd_validate)

    config = group("config", "system configuration")
    p = config.add_parser("show", help="print a config file (default: the built-in embedded system)")
    p.add_argument("--config", "-c")
    p.add_argument("--merged", action="store_true", help="the merged tree (includes, environment, --set)")
    p.add_argument("--set", "-s", action="append", default=[], metavar="PATH=VALUE")
    p.set_defaults(func=cmd_config_show, rig=None, mode=None, connect=[], listen=[])

    from common.registry import command_modules

    for module in command_modules().values():
        module.register(cli)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=getattr(args, "log_level", "INFO").upper(),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return args.func(args)
    except ConfigError as e:
        print(f"myolink: configuration error: {e}", file=sys.stderr)
        return 2
    except UserError as e:
        print(f"myolink: {e}", file=sys.stderr)
        return 2
    except ConnectionError as e:  # worth retrying: the supervisor restarts it
        print(f"myolink: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
