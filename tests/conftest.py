from __future__ import annotations

import os

# headless rendering: MuJoCo picks its GL backend when first imported, so set it before any test does
os.environ.setdefault("MUJOCO_GL", "egl")
# `myolink up` measures this machine's loop floor for 5 s before it starts the services; the tests
# that start `up` judge outcomes, not overruns, so they skip it (test_main_job turns it back on)
os.environ.setdefault("MYOLINK__UP__FLOOR_S", "0")

import pytest

from tests.procs import Hub, train_models


@pytest.fixture
def hub():
    h = Hub()
    yield h
    h.close()


@pytest.fixture(scope="session")
def trained_models(tmp_path_factory):
    """The hand tracker's models, trained once per test session by `myolink train` (seconds)."""
    return train_models(tmp_path_factory.mktemp("models"))
