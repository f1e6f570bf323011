"""One law's task as a stack of one: the controller a ``law:`` task file builds, by hand.

The single task of the seed (Eq. 2-27) is the stack's first level: the tool's
:class:`~qpik.stack.tasks.FrameTask` with the law's rows ``J q_dot = v``. Its resolver is
the stack's, so every form of the seed is one of the stack's (``resolver``):

* ``inverse``: Eq. 4, ``J^-1 v`` (a square J; a step that loses rank is refused);
* ``pinv``: Eq. 7, ``J^+ v``, and Eq. 6 with a nullspace objective a level below;
* ``dls``: Eq. 14, ``J^T (J J^T + lambda^2 I)^-1 v``;
* ``qp``: the same, solved as a QP each step with the joint limits as hard bounds (each
  the exact twin of its closed form where no bound is active).

A nullspace objective (Eq. 10, 11, joint centering) is an
:class:`~qpik.stack.tasks.ObjectiveTask`: a level below the tool with strict priority
(Eq. 6: ``J^+ v + (I - J^+ J) q0_dot``), or in the tool's level with weight ``w``
(``priority: weighted``: ``min ||J x - v||^2 + w ||x - q0_dot||^2``, mink's and pink's
way).
"""

from __future__ import annotations

import math
from typing import Any

from qpik.errors import ConfigError, InvalidArgument
from qpik.laws import Law
from qpik.model.collision import DistanceRows
from qpik.model.objectives import NullspaceObjective
from qpik.model.robot import Robot
from qpik.resolvers import RESOLVERS
from qpik.resolvers.qp.bounds import QPLimits
from qpik.stack.constraints import CollisionAvoidance, Constraint, JointLimits
from qpik.stack.controller import StackController
from qpik.stack.resolver import StackResolver
from qpik.stack.tasks import FrameTask, ObjectiveTask, Task

__all__ = ["nullspace_task", "one_task", "one_task_resolver"]


def nullspace_task(
    objective: NullspaceObjective, priority: str = "strict", weight: float = 1e-3
) -> ObjectiveTask:
    """The nullspace objective of a single task as a task: a level below the tool
    (``strict``, Eq. 6), or beside it with ``weight`` (``weighted``)."""
    if priority == "weighted":
        return ObjectiveTask("nullspace", objective, priority=0, weight=weight)
    return ObjectiveTask("nullspace", objective, priority=1)


def one_task(
    robot: Robot, law: Law, dt: float, resolver: str = "qp", **options: Any
) -> StackController:
    """The controller of one law on the tool, as a ``law:`` task file builds it: the
    tool's :class:`~qpik.stack.tasks.FrameTask` with ``law``, through
    :func:`one_task_resolver` (``options``: its keyword arguments).

    Args:
        robot: The robot. law: The tool's law (Eq. 2, 4, 23, 26). dt: Control step [s].
        resolver: ``inverse``, ``pinv``, ``dls`` or ``qp`` (module docstring).

    Raises:
        InvalidArgument: A robot, law or ``dt`` of the wrong kind, named.
        ConfigError: A resolver or option the stack does not take, named.
    """
    for name, value, kind in (("robot", robot, Robot), ("law", law, Law)):
        if not isinstance(value, kind):
            raise InvalidArgument(
                f"one_task: {name} must be a qpik.{kind.__name__}, got {type(value).__name__}"
            )
    return StackController(
        robot, one_task_resolver(robot, FrameTask("tool", law), dt, resolver, **options)
    )


def one_task_resolver(
    robot: Robot,
    tool: Task,
    dt: float,
    resolver: str = "qp",
    *,
    objective: NullspaceObjective | None = None,
    priority: str = "strict",
    weight: float = 1e-3,
    limits: QPLimits | None = None,
    damping: float | None = None,
    rcond: float = 1e-10,
    solver: str = "daqp",
    backend: str = "auto",
    solver_options: dict[str, Any] | None = None,
    on_failure: str = "fallback",
    scaling: str = "none",
    collision: DistanceRows | None = None,
) -> StackResolver:
    """The stack resolver of the one task ``tool`` (the tool's frame task, or any task of
    level 0) with its resolver form and options.

    Args:
        robot: The robot. tool: The task. dt: Control step [s].
        resolver: ``inverse``, ``pinv``, ``dls`` or ``qp`` (module docstring).
        objective: A nullspace objective (``pinv`` or ``qp``), or None.
        priority: ``strict`` or ``weighted`` (the objective's place, module docstring).
        weight: w of a weighted objective.
        limits: The QP's joint bounds (None: position and velocity).
        damping: lambda (None: 0.05 for ``dls``, else 0).
        rcond: Singular values below ``rcond ||J||_F`` count as zero.
        solver: The QP's solver, by qpsolvers' name.
        backend: How it is called (``auto``, ``direct``, ``qpsolvers``, ``mink``).
        solver_options: Settings replacing qpik's tuned ones (None: those).
        on_failure: ``hold``, ``fallback`` or ``abort``.
        scaling: ``none`` or ``direction`` (:mod:`qpik.stack.scaling`).
        collision: Geom pairs kept apart by the QP's damper rows (None: none).

    Raises:
        InvalidArgument: A ``dt`` that is not a positive time step, named.
        ConfigError: A resolver or option the stack does not take, named.
    """
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not dt > 0 or dt == math.inf:
        raise InvalidArgument(f"one_task: dt must be a positive time step [s], got {dt!r}")
    if resolver not in RESOLVERS:
        raise ConfigError(f"resolver.name: {resolver!r} is none of {', '.join(RESOLVERS)}")
    lam = (0.05 if resolver == "dls" else 0.0) if damping is None else damping
    if not (lam > 0 if resolver == "dls" else lam >= 0) or not math.isfinite(lam):
        raise ConfigError(
            f"resolver.damping: {resolver} needs a finite lambda "
            f"{'> 0' if resolver == 'dls' else '>= 0'}, got {lam!r}"
        )
    tasks: list[Task] = [tool]
    if objective is not None:
        tasks.append(nullspace_task(objective, priority, weight))
    qp = resolver == "qp"
    constraints: list[Constraint] = []
    if qp:
        constraints.append(JointLimits(robot, dt, limits))
        if collision is not None:
            constraints.append(CollisionAvoidance(collision, dt))
    return StackResolver(
        robot,
        dt,
        tasks,
        constraints,
        solver=solver,
        backend=backend,
        solver_options=solver_options,
        qp=qp,
        damping=lam,
        rcond=rcond,
        on_failure=on_failure,
        exact=resolver == "inverse",
        scaling=scaling,
    )
