"""The Franka tests' simulator: one franky-sim for the session (see frankakit.py)."""

from __future__ import annotations

import pytest
from frankakit import FrankySim


@pytest.fixture(scope="session")
def franky():
    """A running franky-sim on 127.0.0.1 (restarted by a test that kills it)."""
    sim = FrankySim()
    sim.start()
    try:
        yield sim
    finally:
        sim.stop()
