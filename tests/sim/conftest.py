"""Fixtures of the simulator tests (the helpers live in tests.fakes.sim)."""

from __future__ import annotations

import pytest

from sim.types import RoadMap
from tests.fakes.sim import straight_map


@pytest.fixture
def road() -> RoadMap:
    return straight_map()
