"""Fixtures of every world test: a private SUMO net cache for the session."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest


@pytest.fixture(scope="session", autouse=True)
def _net_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    old = os.environ.get("PREDGUARD_CACHE")
    os.environ["PREDGUARD_CACHE"] = str(tmp_path_factory.mktemp("predguard_cache"))
    yield
    if old is None:
        os.environ.pop("PREDGUARD_CACHE", None)
    else:
        os.environ["PREDGUARD_CACHE"] = old
