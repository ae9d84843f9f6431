"""`myolink eval prosthesis` given names it does not know: exit 2 with one line, no traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.procs import REPO


@pytest.mark.parametrize(
    ("flag", "value"), [("--objects", "bottle"), ("--modes", "mpc,lqr"), ("--objects", ",")]
)
def test_an_unknown_object_or_force_law_exits_2_with_one_line(flag, value):
    done = subprocess.run([sys.executable, "-m", "common.cli", "eval", "prosthesis", flag, value, "--no-progress"],
                          cwd=REPO, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2, done.stderr[-2000:]
    [line] = done.stderr.strip().splitlines()
    assert flag in line and "choose from" in line
