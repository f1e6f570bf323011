"""Shared fixtures: the shipped robots and a seeded random generator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings

from qpik import BUILTIN_ROBOTS, Robot, builtin_robot_path

# Property tests draw the same examples on every run (CI included): a failure reproduces.
settings.register_profile("qpik", derandomize=True, deadline=None)
settings.load_profile("qpik")


def make_robot(name: str, **kwargs) -> Robot:
    """A shipped robot at its default site."""
    return Robot(builtin_robot_path(name), BUILTIN_ROBOTS[name].site, name=name, **kwargs)


@pytest.fixture
def ur10() -> Robot:
    return make_robot("ur10")


@pytest.fixture
def sawyer() -> Robot:
    return make_robot("sawyer")


@pytest.fixture(params=["ur10", "sawyer"])
def robot(request) -> Robot:
    return make_robot(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A random joint vector inside the limits (and within +-pi for unbounded spans)."""
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    return rng.uniform(lo, hi)
