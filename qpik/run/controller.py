"""The controller: law + resolver, one call per control step."""

from __future__ import annotations

import math

import numpy as np

from qpik.errors import NonFiniteCommand
from qpik.laws import Law, Problem
from qpik.model.robot import Robot
from qpik.reference import Sample
from qpik.resolvers import Resolver

__all__ = ["Controller"]


class Controller:
    """``step(q, sample) -> q_dot``: the IK velocity controller.

    Any law with any resolver. The same object serves the batch loop
    (:func:`qpik.run.kinematic.run`), a physics simulation or a real-time service: it keeps no
    state between steps beyond its preallocated buffers.

    Args:
        robot: The robot whose kinematics the law reads.
        law: Error representation and task velocity (Eq. 2, 4, 23, 26).
        resolver: Joint velocities from the task problem (inverse, pinv, DLS).
    """

    def __init__(self, robot: Robot, law: Law, resolver: Resolver) -> None:
        self.robot = robot
        self.law = law
        self.resolver = resolver
        self.last_problem: Problem | None = None
        self._check_finite = not resolver.checks_finite

    def step(self, q: np.ndarray, sample: Sample) -> np.ndarray:
        """Joint velocity command [rad/s] at measured joints ``q`` for a reference sample.

        Raises:
            SingularConfiguration: The law or resolver has no solution at this state.
            NonFiniteCommand: The command would contain NaN or inf (it is never returned).
        """
        self.robot.update(q)
        problem = self.law.problem(sample)
        self.last_problem = problem
        qd = self.resolver.solve(problem, q)
        # NaN and inf propagate into the dot product (a QP resolver checks its own).
        if self._check_finite and not math.isfinite(qd @ qd):
            raise NonFiniteCommand(
                f"{self.law.name}/{self.resolver.name} produced a non-finite joint velocity "
                "(singular Jacobian or non-finite reference)"
            )
        return qd

    def __repr__(self) -> str:
        return f"Controller(law={self.law.name!r}, resolver={self.resolver.name!r})"
