"""Robots for the tests: the shipped ones at their tool site, and random joint vectors.

Test modules import these from here (``from robotkit import ...``) or, as older modules do,
through ``conftest``; a folder with a ``conftest.py`` of its own (``tests/service/``) would
otherwise shadow the top-level one for the modules collected after it.
"""

from __future__ import annotations

import numpy as np

from qpik import BUILTIN_ROBOTS, Robot, builtin_robot_path

__all__ = ["make_robot", "random_q"]


def make_robot(name: str, **kwargs) -> Robot:
    """A shipped robot at its default site, with its other chains (a two-arm model's)."""
    spec = BUILTIN_ROBOTS[name]
    kwargs.setdefault("chains", spec.chains)
    return Robot(builtin_robot_path(name), spec.site, name=name, **kwargs)


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A random joint vector inside the limits (and within +-pi for unbounded spans)."""
    lo = np.maximum(robot.q_min, -np.pi)
    hi = np.minimum(robot.q_max, np.pi)
    return rng.uniform(lo, hi)
