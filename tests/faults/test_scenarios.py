"""Every fault scenario in deploy/faults/ runs the whole system and must meet its expectations.

Each run keeps its recording in the test's folder for the post-mortem (the path is in the
failure message)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.procs import REPO

pytestmark = [pytest.mark.integration, pytest.mark.slow]
SCENARIOS = sorted((REPO / "deploy" / "faults").glob("*.toml"))


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[s.stem for s in SCENARIOS])
def test_scenario_meets_its_expectations(scenario, trained_models, tmp_path):
    models = trained_models
    done = subprocess.run(
        [sys.executable, "-m", "common.cli", "up", "--scenario", str(scenario), "--json", "--no-progress", "--no-floor",
         "--set", f'up.run_dir="{tmp_path / "run"}"',
         "--set", f'hand_tracker.gesture_model="{models / "gesture.json"}"',
         "--set", f'hand_tracker.force_model="{models / "force.json"}"'],
        cwd=REPO, capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert done.stdout, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    failed = {k: v for k, v in summary["expectations"].items() if not v["ok"]}
    print(f"\n{scenario.stem}: " + json.dumps({k: v["actual"] for k, v in summary["expectations"].items()}))
    assert summary["expectations"] and not failed, f"{failed}; recording: {summary['recording']}"
    assert done.returncode == 0
