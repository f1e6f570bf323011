"""qpik: task-space inverse-kinematics control of robot arms.

The seed assignment's closed-loop IK laws (resolved rate, Euler-angle, angle-axis and
quaternion errors; inverse, pseudoinverse with nullspace objectives, damped least
squares) on MuJoCo models. Data flows one way::

    task.yaml -> TaskConfig -> Robot + Reference -> loop.run -> Results -> CSV, JSON, plots
                                                  |
                                  Controller = Law + Resolver  (q, sample) -> q_dot

Quick use::

    import qpik
    results = qpik.run_task("tasks/ur10_seed.yaml")
    print(results.summary()["max_e_pos"])
"""

from qpik.config import TaskConfig, load_task_config, parse_task_config
from qpik.errors import (
    ConfigError,
    ControlError,
    NonFiniteCommand,
    QpikError,
    RobotModelError,
    SingularConfiguration,
    StartError,
)
from qpik.laws import LAWS, AngleAxisLaw, EulerLaw, Gains, Law, OpenLoopLaw, Problem, QuaternionLaw
from qpik.model.objectives import OBJECTIVES, ConditionNumber, JointCentering, Manipulability
from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path
from qpik.record.results import Results
from qpik.reference import Reference, Sample, seed_reference, waypoint_reference
from qpik.resolvers import (
    RESOLVERS,
    DampedLeastSquares,
    InverseResolver,
    PseudoinverseResolver,
    Resolver,
)
from qpik.run.controller import Controller
from qpik.run.kinematic import run
from qpik.task import Task, build_task, load_task, run_task

__version__ = "0.1.0"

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
    "DampedLeastSquares",
    "EulerLaw",
    "Gains",
    "InverseResolver",
    "JointCentering",
    "Law",
    "Manipulability",
    "NonFiniteCommand",
    "OpenLoopLaw",
    "Problem",
    "PseudoinverseResolver",
    "QpikError",
    "QuaternionLaw",
    "Reference",
    "Resolver",
    "Results",
    "Robot",
    "RobotModelError",
    "Sample",
    "SingularConfiguration",
    "StartError",
    "Task",
    "TaskConfig",
    "build_task",
    "builtin_robot_path",
    "load_task",
    "load_task_config",
    "parse_task_config",
    "run",
    "run_task",
    "seed_reference",
    "waypoint_reference",
]
