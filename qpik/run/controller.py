"""The controller: law + resolver, one call per control step."""

from __future__ import annotations

import math
import time

import numpy as np

from qpik.errors import NonFiniteCommand
from qpik.laws import Law, Problem
from qpik.model.robot import Robot
from qpik.reference import Sample
from qpik.resolvers import Resolver

__all__ = ["Controller"]

_clock = time.perf_counter_ns


class Controller:
    """``step(q, sample) -> q_dot``: the IK velocity controller.

    Any law with any resolver. The same object serves the batch run, a physics
    simulation, the benchmark and a real-time service (all through
    :class:`~qpik.run.stepper.Stepper`): it keeps no state between steps beyond its
    preallocated buffers and the resolver's own (see :meth:`reset`).

    Args:
        robot: The robot whose kinematics the law reads.
        law: Error representation and task velocity (Eq. 2, 4, 23, 26).
        resolver: Joint velocities from the task problem (inverse, pinv, DLS, QP).
    """

    def __init__(self, robot: Robot, law: Law, resolver: Resolver) -> None:
        self.robot = robot
        self.law = law
        self.resolver = resolver
        self.last_problem: Problem | None = None
        self.solve_ns = 0  # [ns] the resolver's share of the last step
        self._check_finite = not resolver.checks_finite
        # A resolver that scales the feedforward (QP direction scaling) gets the
        # reference twist, in the law's task rows, before each solve.
        self._feedforward = getattr(resolver, "wants_feedforward", False)
        self._rows = law.rows

    def reset(self) -> None:
        """Start a run at rest (the resolver forgets its previous command)."""
        self.last_problem = None
        self.resolver.reset()

    def step(self, q: np.ndarray, sample: Sample) -> np.ndarray:
        """Joint velocity command [rad/s] at measured joints ``q`` for a reference sample.

        Returns a buffer that the next call overwrites.

        Raises:
            SingularConfiguration: The law or resolver has no solution at this state.
            NonFiniteCommand: The command would contain NaN or inf (it is never returned).
        """
        self.robot.update(q)
        problem = self.law.problem(sample)
        self.last_problem = problem
        if self._feedforward:
            if self._rows is None:
                self.resolver.feedforward[:] = sample.twist
            else:
                np.take(sample.twist, self._rows, out=self.resolver.feedforward)
        t0 = _clock()
        qd = self.resolver.solve(problem, q)
        self.solve_ns = _clock() - t0
        # NaN and inf propagate into the dot product (a QP resolver checks its own).
        if self._check_finite and not math.isfinite(qd @ qd):
            raise NonFiniteCommand(
                f"{self.law.name}/{self.resolver.name} produced a non-finite joint velocity "
                "(singular Jacobian or non-finite reference)"
            )
        return qd

    def __repr__(self) -> str:
        return f"Controller(law={self.law.name!r}, resolver={self.resolver.name!r})"
