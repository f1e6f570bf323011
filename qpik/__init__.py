"""qpik: task-space inverse-kinematics control of robot arms.

The seed assignment's closed-loop IK laws (resolved rate, Euler-angle, angle-axis and
quaternion errors; inverse, pseudoinverse with nullspace objectives, damped least
squares) on MuJoCo models. Data flows one way::

    task.yaml -> TaskConfig -> Robot + Reference -> Stepper -> Results -> CSV, JSON, plots
                                                  |   (plant: kinematic | physics)
                      Controller = a stack of tasks (a law's one task: a stack of one)
                                                            (q, sample) -> q_dot

Quick use::

    import qpik
    results = qpik.run_task("tasks/ur10_seed.yaml")
    print(results.summary()["max_e_pos"])
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Where each public name lives: imported on first use, so that a script that only
#: talks to a service (``from qpik.client import Client``) loads neither numba nor
#: MuJoCo, and ``import qpik`` costs what the names used cost.
_WHERE: dict[str, str] = {
    "TaskConfig": "qpik.config",
    "load_task_config": "qpik.config",
    "parse_task_config": "qpik.config",
    "ConfigError": "qpik.errors",
    "ControlError": "qpik.errors",
    "InvalidArgument": "qpik.errors",
    "InvalidTarget": "qpik.errors",
    "NonFiniteCommand": "qpik.errors",
    "QpikError": "qpik.errors",
    "RobotModelError": "qpik.errors",
    "SingularConfiguration": "qpik.errors",
    "StartError": "qpik.errors",
    "AngleAxisLaw": "qpik.laws",
    "EulerLaw": "qpik.laws",
    "Gains": "qpik.laws",
    "LAWS": "qpik.laws",
    "Law": "qpik.laws",
    "OpenLoopLaw": "qpik.laws",
    "Problem": "qpik.laws",
    "QuaternionLaw": "qpik.laws",
    "ConditionNumber": "qpik.model.objectives",
    "JointCentering": "qpik.model.objectives",
    "Manipulability": "qpik.model.objectives",
    "OBJECTIVES": "qpik.model.objectives",
    "BUILTIN_ROBOTS": "qpik.model.robot",
    "Robot": "qpik.model.robot",
    "builtin_robot_path": "qpik.model.robot",
    "Results": "qpik.record.results",
    "Reference": "qpik.reference",
    "Sample": "qpik.reference",
    "Target": "qpik.reference",
    "seed_reference": "qpik.reference",
    "waypoint_reference": "qpik.reference",
    "QPLimits": "qpik.resolvers",
    "QPStatus": "qpik.resolvers",
    "RESOLVERS": "qpik.resolvers",
    "Controller": "qpik.stack.controller",
    "one_task": "qpik.stack.one_task",
    "KinematicPlant": "qpik.run.kinematic",
    "PhysicsParams": "qpik.run.physics",
    "PhysicsPlant": "qpik.run.physics",
    "Measurement": "qpik.run.plant",
    "Plant": "qpik.run.plant",
    "Stepper": "qpik.run.stepper",
    "Tracking": "qpik.run.stepper",
    "follow": "qpik.run.stepper",
    "write_results": "qpik.sinks.files",
    "Run": "qpik.task",
    "build_task": "qpik.task",
    "load_task": "qpik.task",
    "run_task": "qpik.task",
}

if TYPE_CHECKING:  # the static view, for type checkers and editors
    from qpik.config import TaskConfig, load_task_config, parse_task_config
    from qpik.errors import (
        ConfigError,
        ControlError,
        InvalidTarget,
        NonFiniteCommand,
        QpikError,
        RobotModelError,
        SingularConfiguration,
        StartError,
    )
    from qpik.laws import (
        LAWS,
        AngleAxisLaw,
        EulerLaw,
        Gains,
        Law,
        OpenLoopLaw,
        Problem,
        QuaternionLaw,
    )
    from qpik.model.objectives import OBJECTIVES, ConditionNumber, JointCentering, Manipulability
    from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path
    from qpik.record.results import Results
    from qpik.reference import Reference, Sample, Target, seed_reference, waypoint_reference
    from qpik.resolvers import (
        RESOLVERS,
        QPLimits,
        QPStatus,
    )
    from qpik.run.kinematic import KinematicPlant
    from qpik.run.physics import PhysicsParams, PhysicsPlant
    from qpik.run.plant import Measurement, Plant
    from qpik.run.stepper import Stepper, Tracking, follow
    from qpik.sinks.files import write_results
    from qpik.stack.controller import Controller
    from qpik.stack.one_task import one_task
    from qpik.task import Run, build_task, load_task, run_task


#: The single-task resolvers before the one controller, and the form that replaces each.
_GONE = {
    "InverseResolver": "inverse",
    "PseudoinverseResolver": "pinv",
    "DampedLeastSquares": "dls",
    "QPResolver": "qp",
    "Resolver": "qp",
}


def __getattr__(name: str) -> Any:
    """A public name of :data:`__all__`, imported from its module on first use (``Task``,
    the old name of :class:`~qpik.task.Run`, with a deprecation warning)."""
    if name == "Task":
        from qpik import task

        return task.__getattr__("Task")
    if name in _GONE:
        raise AttributeError(
            f"qpik.{name} is gone: a law's task is a stack of one, the one controller's; "
            f"build it with qpik.one_task(robot, law, dt, {_GONE[name]!r})"
        )
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'qpik' has no attribute {name!r}")
    value = getattr(importlib.import_module(where), name)
    globals()[name] = value  # next time without this call
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "BUILTIN_ROBOTS",
    "LAWS",
    "OBJECTIVES",
    "RESOLVERS",
    "AngleAxisLaw",
    "ConditionNumber",
    "ConfigError",
    "ControlError",
    "Controller",
    "EulerLaw",
    "Gains",
    "InvalidArgument",
    "InvalidTarget",
    "JointCentering",
    "KinematicPlant",
    "Law",
    "Manipulability",
    "Measurement",
    "NonFiniteCommand",
    "OpenLoopLaw",
    "PhysicsParams",
    "PhysicsPlant",
    "Plant",
    "Problem",
    "QPLimits",
    "QPStatus",
    "QpikError",
    "QuaternionLaw",
    "Reference",
    "Results",
    "Robot",
    "RobotModelError",
    "Run",
    "Sample",
    "SingularConfiguration",
    "StartError",
    "Stepper",
    "Target",
    "TaskConfig",
    "Tracking",
    "build_task",
    "builtin_robot_path",
    "follow",
    "load_task",
    "load_task_config",
    "one_task",
    "parse_task_config",
    "run_task",
    "seed_reference",
    "waypoint_reference",
    "write_results",
]
