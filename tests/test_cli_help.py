"""Every command's --help renders: argparse formats help strings with %, so a stray % in one
of them crashes `myolink GROUP --help` with a traceback instead of printing the usage."""

from __future__ import annotations

import argparse

from common.cli import build_parser


def _parsers(parser: argparse.ArgumentParser, path: str = "myolink"):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _parsers(child, f"{path} {name}")


def test_every_command_formats_its_help() -> None:
    seen = []
    for path, parser in _parsers(build_parser()):
        assert parser.format_help(), path  # raises on a bad % in any help string
        seen.append(path)
    assert "myolink eval force" in seen and len(seen) > 30
