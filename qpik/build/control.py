"""The controller of a task file: its law, the stack of its tasks (a ``law:`` file's one
task a stack of one), joint limits, collision rows and safety filter."""

from __future__ import annotations

from collections.abc import Generator

from qpik.build.robot import (
    joint_vector,
)
from qpik.config import LimitsConfig, TaskConfig
from qpik.errors import ConfigError
from qpik.laws import LAWS, Gains, Law
from qpik.model.collision import DistanceRows, PairSet
from qpik.model.robot import Robot
from qpik.resolvers import QPLimits
from qpik.run.controller_like import ControllerLike
from qpik.run.safety import SafetyFilter

__all__ = [
    "build_collision",
    "build_controller",
    "build_law",
    "build_limits",
    "build_safety",
    "check_rows",
    "controller_pieces",
]


def build_law(cfg: TaskConfig, robot: Robot) -> Law:
    """The tool's law on the path (``law:``, or the path task's own) on ``robot``, its rows
    checked against the arm's joints (:func:`check_rows`)."""
    lc = cfg.path_law()
    g = lc.gains()
    law = LAWS[lc.name](robot, Gains.of(g.position, g.orientation), mask=lc.mask)
    check_rows(robot, law.m, lc.mask)
    return law


def build_controller(cfg: TaskConfig, robot: Robot, dt: float) -> ControllerLike:
    """The task's controller at period ``dt``: the stack of its ``tasks:``, or a ``law:``
    file's one task as a stack of one (:class:`~qpik.stack.StackController`, both). The one builder of a controller: the
    batch run, the service's checks and its loop's configure all call it (the loop
    through :func:`controller_pieces`)."""
    pieces = controller_pieces(cfg, robot, dt)
    while True:
        try:
            next(pieces)
        except StopIteration as done:
            return done.value


def controller_pieces(
    cfg: TaskConfig, robot: Robot, dt: float
) -> Generator[None, None, ControllerLike]:
    """:func:`build_controller` in pieces, a ``yield`` between them (the law; the stack),
    so that a control loop can build one between its steps; the
    controller is the generator's return value."""
    law = build_law(cfg, robot)
    yield
    from qpik.stack.build import build_stack  # (the stack imports the builders here)

    return build_stack(cfg, robot, dt, law, build_collision(cfg, robot))


def check_rows(robot: Robot, rows: int, mask: list[int] | None) -> None:
    """Refuse a tool task with more rows than the arm has joints (it could track none of
    them exactly): a short arm needs ``law.mask``.

    Raises:
        ConfigError: Naming ``law.mask`` and how many rows the arm can take.
    """
    if rows <= robot.n:
        return
    given = "its mask keeps" if mask is not None else "the law has"
    raise ConfigError(
        f"law.mask: {robot.name} has {robot.n} joints and {given} {rows} task rows; keep at "
        f"most {robot.n}, e.g. law.mask: [1, 1, 1, 0, 0, 0] for the position"
    )


def build_safety(cfg: TaskConfig, controller: ControllerLike, dt: float) -> SafetyFilter | None:
    """The task's safety filter (None when every feature is off). Its collision check
    runs where the resolver does not already keep the pairs apart (a closed form, or a QP
    with ``collision.constraint: false``)."""
    params = cfg.safety  # (SafetyParams is the safety block's class)
    rows = None
    constrained = getattr(controller.resolver, "collision", None) is not None
    if params.collision and cfg.collision is not None and not constrained:
        rows = build_collision(cfg, controller.robot)
    if params.collision and rows is None:  # nothing for it to do
        params = params.model_copy(update={"collision": False})
    if not params.enabled:
        return None
    return SafetyFilter(controller.robot, params, dt, controller.law.rows, rows)


def build_collision(cfg: TaskConfig, robot: Robot) -> DistanceRows | None:
    """The task's geom pairs and their damper rows (None without a collision block)."""
    cc = cfg.collision
    if cc is None:
        return None
    pairs = PairSet(
        robot.model, robot.joint_ids, [o.name for o in cc.obstacles], [(a, b) for a, b in cc.pairs]
    )
    return DistanceRows(robot, pairs, cc.minimum_distance, cc.detection_distance, cc.gain)


def build_limits(lim: LimitsConfig, robot: Robot, field: str) -> QPLimits:
    """The :class:`~qpik.resolvers.QPLimits` of a limits block (``resolver.limits``, a
    stack's ``joint_limits`` constraint); ``field`` names it in errors."""
    if isinstance(lim.acceleration, list):  # one per joint: as many as the robot has
        joint_vector(lim.acceleration, robot, f"{field}.acceleration")
    return QPLimits(**{name: getattr(lim, name) for name in QPLimits.model_fields})
