from __future__ import annotations

import pytest

from tests.procs import Hub


@pytest.fixture
def hub():
    h = Hub()
    yield h
    h.close()
