"""Acquisition's commands: `data import` (shared datasets into the interchange format)."""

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


def cmd_data_import(args: argparse.Namespace) -> int:
    from services.acquisition.importers import import_dataset

    try:
        files = import_dataset(args.src, args.dest, args.kind)
    except ValueError as e:
        raise UserError(str(e)) from None
    print(f"wrote {len(files)} recordings to {args.dest}")
    return 0
