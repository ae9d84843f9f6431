"""The live view's command: `myolink view`."""

from __future__ import annotations

import argparse
import json

from common.cli import CommandLine, run_as


def register(cli: CommandLine) -> None:
    p = cli.add(
        "view", cmd_view, "live view: stream every key to Foxglove over a WebSocket (ws://127.0.0.1:8765)"
    )
    p.add_argument("--port", type=int, help="WebSocket port (default 8765)")
    p.add_argument("--host", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--duration", type=float, default=0.0)


def cmd_view(args: argparse.Namespace) -> int:
    extra = []
    if args.port is not None:
        extra.append(f"view.port={args.port}")
    if args.host:
        extra.append(f"view.host={json.dumps(args.host)}")
    return run_as(args, "view", extra)
