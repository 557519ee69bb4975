"""Fixtures of the evaluation tests: a tiny scenario (a few seconds of sim time) and a
small GOA swarm so that every episode takes well under a second of CPU."""
from __future__ import annotations

from pathlib import Path

import pytest

TINY = Path(__file__).resolve().parent / "data" / "tiny.yaml"
FAST = ("planner:swarm_size=20",)   # --set items for quick episodes


@pytest.fixture(scope="session")
def tiny() -> str:
    return str(TINY)
