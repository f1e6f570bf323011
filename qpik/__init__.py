"""qpik: task-space inverse-kinematics control of robot arms.

The seed assignment's closed-loop IK laws (resolved rate, Euler-angle, angle-axis and
quaternion errors; inverse, pseudoinverse with nullspace objectives, damped least
squares) on MuJoCo models. Data flows one way::

    task.yaml -> TaskConfig -> Robot + Reference -> Stepper -> Results -> CSV, JSON, plots
                                                  |   (plant: kinematic | physics)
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
    InvalidTarget,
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
from qpik.reference import Reference, Sample, Target, seed_reference, waypoint_reference
from qpik.resolvers import (
    RESOLVERS,
    DampedLeastSquares,
    InverseResolver,
    PseudoinverseResolver,
    QPLimits,
    QPResolver,
    QPStatus,
    Resolver,
)
from qpik.run.controller import Controller
from qpik.run.kinematic import KinematicPlant
from qpik.run.physics import PhysicsParams, PhysicsPlant
from qpik.run.plant import Measurement, Plant
from qpik.run.stepper import Stepper, Tracking, follow
from qpik.sinks.files import write_results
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
    "InvalidTarget",
    "InverseResolver",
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
    "PseudoinverseResolver",
    "QPLimits",
    "QPResolver",
    "QPStatus",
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
    "Stepper",
    "Target",
    "Task",
    "TaskConfig",
    "Tracking",
    "build_task",
    "builtin_robot_path",
    "follow",
    "load_task",
    "load_task_config",
    "parse_task_config",
    "run_task",
    "seed_reference",
    "waypoint_reference",
    "write_results",
]
