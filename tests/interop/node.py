"""Run the reference clients of tests/interop (node packages pinned in package.json)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def node_modules() -> Path:
    """Install the pinned packages once (npm ci, from the lock file); skip without node/npm."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("node and npm are needed for the reference clients (apt-get install nodejs npm)")
    stamp = HERE / "node_modules" / ".installed"
    lock = (HERE / "package-lock.json").read_bytes()
    if not stamp.exists() or stamp.read_bytes() != lock:
        subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--ignore-scripts", "--loglevel=error"],
                       cwd=HERE, check=True, capture_output=True, timeout=600)  # fmt: skip
        stamp.write_bytes(lock)
    return HERE / "node_modules"


def check_schemas(channels: dict[str, dict], tmp: Path) -> list[dict]:
    """Foxglove's parser and ajv over {topic: {name, schema, messages}}: one result per topic."""
    node_modules()
    src = tmp / "channels.json"
    src.write_text(json.dumps(channels))
    done = subprocess.run(["node", str(HERE / "foxglove_schemas.js"), str(src)], capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    results = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    if not results:
        raise RuntimeError(done.stderr[-2000:])
    return results
