"""Acquisition's commands: `data import` (shared datasets into the interchange format) and
`bench synthetic` (the synthetic operator's CPU per simulated second)."""

from __future__ import annotations

import argparse

from common.cli import CommandLine
from common.errors import UserError


def register(cli: CommandLine) -> None:
    p = cli.data.add_parser(
        "import", help="convert a shared dataset into the interchange format (.npz folder)"
    )
    p.add_argument("src", help="dataset folder, e.g. ../shared/data/grip-force-myo-fsr")
    p.add_argument("dest", help="output folder (outside the repository)")
    p.add_argument(
        "--kind", help="grip-force-myo-fsr, gestures-3dc or arm-imu-s2s (default: the folder's name)"
    )
    p.set_defaults(func=cmd_data_import)
    p = cli.bench.add_parser("synthetic", help="the synthetic operator's CPU per simulated second")
    p.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per repeat")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench_synthetic)


def cmd_bench_synthetic(args: argparse.Namespace) -> int:
    from services.acquisition.bench import main

    if args.seconds <= 0 or args.repeats < 1:
        raise UserError("--seconds must be > 0 and --repeats ≥ 1")
    return main(
        [f"--seconds={args.seconds}", f"--repeats={args.repeats}"] + (["--json"] if args.json else [])
    )


def cmd_data_import(args: argparse.Namespace) -> int:
    from services.acquisition.importers import import_dataset

    try:
        files = import_dataset(args.src, args.dest, args.kind)
    except ValueError as e:
        raise UserError(str(e)) from None
    print(f"wrote {len(files)} recordings to {args.dest}")
    return 0
