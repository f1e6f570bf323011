"""From a task file's ``tasks:`` and ``constraints:`` to the stack's objects."""

from __future__ import annotations

from qpik.config import FrameTaskConfig, TaskConfig
from qpik.errors import ConfigError
from qpik.laws import Law
from qpik.model.collision import DistanceRows
from qpik.model.objectives import OBJECTIVES
from qpik.model.robot import Robot
from qpik.stack.constraints import CONSTRAINTS, CollisionAvoidance, Constraint, JointLimits
from qpik.stack.context import BuildContext
from qpik.stack.controller import StackController
from qpik.stack.one_task import nullspace_task
from qpik.stack.resolver import StackResolver
from qpik.stack.tasks import TASKS, FrameTask, Task

__all__ = ["build_stack"]


def build_stack(
    cfg: TaskConfig, robot: Robot, dt: float, path_law: Law, collision: DistanceRows | None
) -> StackController:
    """The controller of a validated :class:`~qpik.config.TaskConfig`: its ``tasks:``, or
    a ``law:`` task file's one task (and its nullspace objective) as a stack of one
    (:mod:`qpik.stack.one_task`).

    ``path_law`` is the tool's law on the run's path: the path task's (a frame task with
    ``target: path``), or, where no task follows the path, a task ``tool`` at priority 0
    added first. ``collision`` is the task's :class:`~qpik.model.collision.DistanceRows`
    (None: no collision block).

    Raises:
        ConfigError: A frame, joint or value the robot does not have; the message names the
            field (``tasks.NAME.frame``, ``constraints[i].joints``).
    """
    ctx = BuildContext(cfg, robot, dt, path_law, collision)
    entries = cfg.tasks or []
    tasks: list[Task] = []
    if not any(isinstance(t, FrameTaskConfig) and t.target == "path" for t in entries):
        tasks.append(FrameTask("tool", path_law))
    for tc in entries:  # each entry's class builds it (qpik.stack.register_task adds one)
        tasks.append(TASKS[tc.type].from_config(tc, ctx))
    rc = cfg.resolver
    ns = rc.nullspace
    if ns is not None:  # (a law: task file's only; tasks: give it as an objective task)
        objective = OBJECTIVES[ns.objective](robot, ns.gain)
        tasks.append(nullspace_task(objective, rc.priority, rc.weight))
    constraints = _constraints(ctx)
    qp = rc.name == "qp"
    resolver = StackResolver(
        robot,
        dt,
        tasks,
        constraints if qp else (),
        solver=rc.solver,
        backend=rc.backend,
        solver_options=rc.solver_options or None,
        qp=qp,
        damping=rc.lambda_(),
        rcond=rc.rcond,
        on_failure=rc.on_failure,
        compiled=cfg.compiled,
        exact=rc.name == "inverse",
        scaling=rc.scaling,
    )
    return StackController(robot, resolver)


def _constraints(ctx: BuildContext) -> list[Constraint]:
    cfg = ctx.cfg
    out: list[Constraint] = []
    limits_block = cfg.resolver.limits
    if cfg.constraints is None:  # the default: the resolver's limits, and the collision rows
        out.append(JointLimits.from_config(limits_block, ctx, "resolver.limits"))
        if ctx.collision is not None and cfg.collision is not None and cfg.collision.constraint:
            out.append(CollisionAvoidance(ctx.collision, ctx.dt))
        return out
    for i, cc in enumerate(cfg.constraints):
        out.append(CONSTRAINTS[cc.type].from_config(cc, ctx, f"constraints[{i}]"))
    if not any(isinstance(c, JointLimits) for c in out):  # never without the robot's limits
        out.insert(0, JointLimits.from_config(limits_block, ctx, "resolver.limits"))
    if sum(isinstance(c, JointLimits) for c in out) > 1:
        raise ConfigError("constraints: at most one joint_limits")
    return out
