"""The kinematic control loop: q_{k+1} = q_k + q_dot_k dt (Eq. 2, 3, 16 integrated by Euler)."""

from __future__ import annotations

import time

import numpy as np

from qpik.errors import ControlError
from qpik.record.results import Results, StepLog
from qpik.reference import Reference
from qpik.resolvers import QPResolver
from qpik.run.controller import Controller

__all__ = ["run"]


def run(
    controller: Controller, reference: Reference, q0: np.ndarray, meta: dict | None = None
) -> Results:
    """Follow ``reference`` from ``q0`` with ``controller``, one step per sample.

    At step k the robot is at ``q_k``; the controller returns ``q_dot_k`` for sample k,
    and the loop integrates ``q_{k+1} = q_k + q_dot_k dt``. Every per-step quantity is
    written into arrays allocated before the loop; ``step_us`` times the controller call
    alone (kinematics, law and resolver), not the recording. For a QP resolver each step
    also records the closed-form velocity's difference, the active bounds, the status and
    the solve time (:class:`~qpik.record.results.QPRecord`).

    Raises:
        ControlError: A step failed (singular, non-finite); the message names the step.
    """
    robot = controller.robot
    N, dt = len(reference), reference.dt
    resolver = controller.resolver
    log = StepLog(N, robot.n, qp=isinstance(resolver, QPResolver))
    if log.qp is not None:
        resolver.reset()
    q = np.array(q0, dtype=float)
    clock = time.perf_counter_ns
    for k in range(N):
        sample = reference.sample(k)
        t0 = clock()
        try:
            qd = controller.step(q, sample)
        except ControlError as exc:
            raise type(exc)(str(exc), step=k, t=k * dt) from None
        log.step_ns[k] = clock() - t0
        log.record(k, q, qd, robot, controller.last_problem.error)
        if log.qp is not None:
            # The closed form of the same law at the same state, outside the timed step.
            log.qp.record(k, qd, controller.last_problem, resolver)
        q += qd * dt
    return log.results(robot, reference, q, dict(meta or {}))
