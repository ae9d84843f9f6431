"""The wheel, installed without -e into a fresh venv, runs the main job from an empty folder.

Only the wheel's own files are used: the scenario and the built-in config must ship inside it
(package data). Its dependencies come from the project's venv (a path entry, so nothing is
downloaded); the editable install there is not active in the new venv.
"""

from __future__ import annotations

import json
import site
import subprocess
import sys
import venv
import zipfile

import pytest

from tests.procs import REPO

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def test_the_installed_wheel_runs_the_main_job_from_an_empty_folder(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(dist), str(REPO)], check=True, capture_output=True)  # fmt: skip
    [wheel] = dist.glob("myolink-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "common/world/scenarios/reach_grasp_lift.toml" in names and "common/embedded.toml" in names
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                   check=True, capture_output=True)  # fmt: skip
    [new_site] = (env_dir / "lib").glob("python3*/site-packages")
    (new_site / "deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    empty = tmp_path / "empty"
    empty.mkdir()
    where = subprocess.run([str(py), "-c", "import common; print(common.__file__)"], cwd=empty,
                           check=True, capture_output=True, text=True).stdout  # fmt: skip
    assert where.startswith(str(new_site)), f"common imported from {where}, not the wheel"
    run = subprocess.run([str(env_dir / "bin" / "myolink"), "up", "--duration", "25", "--json", "--no-progress"],
                         cwd=empty, capture_output=True, text=True, timeout=180)  # fmt: skip
    assert run.returncode == 0, run.stderr[-3000:]
    summary = json.loads(run.stdout)
    print("wheel run:", summary["outcome"], summary["latency"]["end_to_end_ms"].get("p50"))
    assert all(s["restarts"] == 0 for s in summary["services"].values()), summary["services"]
    assert summary["services"]["acquisition"]["counters"]["published"] > 1000  # the scenario was found
    assert summary["outcome"]["grasped"], summary["outcome"]
    assert (empty / "runs" / "models" / "gesture.json").exists()  # trained on first start
