"""The kinematic control loop: q_{k+1} = q_k + q_dot_k dt (Eq. 2, 3, 16 integrated by Euler)."""

from __future__ import annotations

import time

import numpy as np

from .controller import Controller
from .errors import ControlError
from .reference import Reference
from .resolvers import QPResolver
from .results import QPRecord, Results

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
    the solve time (:class:`~qpik.results.QPRecord`).

    Raises:
        ControlError: A step failed (singular, non-finite); the message names the step.
    """
    robot = controller.robot
    N, n, dt = len(reference), robot.n, reference.dt
    q_log = np.empty((N, n))
    qd_log = np.empty((N, n))
    pos = np.empty((N, 3))
    quat = np.empty((N, 4))
    err = np.empty((N, 6))
    jac = np.empty((N, 6, n))
    step_ns = np.empty(N, dtype=np.int64)
    resolver = controller.resolver
    qp = QPRecord.empty(N) if isinstance(resolver, QPResolver) else None
    if qp is not None:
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
        step_ns[k] = clock() - t0
        q_log[k] = q
        qd_log[k] = qd
        pos[k] = robot.position
        quat[k] = robot.quat()
        err[k] = controller.last_problem.error
        jac[k] = robot.jacobian()
        if qp is not None:
            # The closed form of the same law at the same state, outside the timed step.
            qp.record(k, qd, resolver.closed_form(controller.last_problem, q), resolver)
        q += qd * dt
    return Results(
        robot=robot,
        reference=reference,
        q=q_log,
        qd=qd_log,
        position=pos,
        quat=quat,
        law_error=err,
        jacobian=jac,
        step_us=step_ns / 1e3,
        q_final=q,
        meta=dict(meta or {}),
        qp=qp,
    )
