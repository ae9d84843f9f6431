"""The replay's command: `myolink replay FILE`."""

from __future__ import annotations

import argparse
import json

from common.cli import CommandLine, run_as


def register(cli: CommandLine) -> None:
    p = cli.add("replay", cmd_replay, "republish an MCAP recording on its original keys")
    p.add_argument("file")
    p.add_argument("--speed", type=float, default=1.0)
    p.add_argument("--loop", action="store_true")
    p.add_argument("--no-restamp", action="store_true", help="keep the recorded header stamps")
    p.add_argument("--duration", type=float, default=0.0)


def cmd_replay(args: argparse.Namespace) -> int:
    extra = [f"replay.file={json.dumps(args.file)}", f"replay.speed={args.speed}"]
    if args.loop:
        extra.append("replay.loop=true")
    if args.no_restamp:
        extra.append("replay.restamp=false")
    return run_as(args, "replay", extra)
