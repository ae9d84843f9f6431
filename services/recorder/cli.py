"""The recorder's commands: `myolink record`, `myolink bench recorder`."""

from __future__ import annotations

import argparse
import json

from common.cli import CommandLine, run_as


def register(cli: CommandLine) -> None:
    p = cli.add("record", cmd_record, "record every myolink/** message into an MCAP file")
    p.add_argument("--out", "-o", help="output file ({time} and {rig} are filled in)")
    p.add_argument("--key", help="key expression to record (default: this rig, myolink/<rig>/**)")
    p.add_argument("--duration", type=float, default=0.0)
    p = cli.bench.add_parser(
        "recorder", help="the recorder's CPU per recorded message (a recording replayed)"
    )
    p.add_argument("recording", help="an MCAP the recorder wrote (runs/<time>/recording.mcap)")
    p.add_argument("--messages", type=int, default=20_000, help="its first N messages")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--zstd-level", type=int, help="the chunks' zstd level (default: the recorder's)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_recorder)


def cmd_bench_recorder(args: argparse.Namespace) -> int:
    from common.errors import UserError
    from services.recorder.bench import main

    if args.messages < 1 or args.repeats < 1:
        raise UserError("--messages and --repeats must be ≥ 1")
    flags = [f"--messages={args.messages}", f"--repeats={args.repeats}"] + (["--json"] if args.json else [])
    if args.zstd_level is not None:
        flags.append(f"--zstd-level={args.zstd_level}")
    return main([args.recording, *flags])


def cmd_record(args: argparse.Namespace) -> int:
    extra = [f"recorder.out={json.dumps(args.out)}"] if args.out else []
    if args.key:
        extra.append(f"recorder.key_expr={json.dumps(args.key)}")
    return run_as(args, "recorder", extra)
