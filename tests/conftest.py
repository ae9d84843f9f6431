from __future__ import annotations

import os

# headless rendering: MuJoCo picks its GL backend when first imported, so set it before any test does
os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

from tests.procs import Hub


@pytest.fixture
def hub():
    h = Hub()
    yield h
    h.close()
