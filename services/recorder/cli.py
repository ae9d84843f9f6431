"""The recorder's command: `myolink record`."""

from __future__ import annotations

import argparse
import json

from common.cli import CommandLine, run_as


def register(cli: CommandLine) -> None:
    p = cli.add("record", cmd_record, "record every myolink/** message into an MCAP file")
    p.add_argument("--out", "-o", help="output file ({time} and {rig} are filled in)")
    p.add_argument("--key", help="key expression to record (default: this rig, myolink/<rig>/**)")
    p.add_argument("--duration", type=float, default=0.0)


def cmd_record(args: argparse.Namespace) -> int:
    extra = [f"recorder.out={json.dumps(args.out)}"] if args.out else []
    if args.key:
        extra.append(f"recorder.key_expr={json.dumps(args.key)}")
    return run_as(args, "recorder", extra)
