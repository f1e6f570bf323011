"""Task configs: the YAML schema, validated at the edge with pydantic.

A task names a robot, a reference, a law, a resolver and a start. Everything is checked
when the config is read: unknown keys, wrong types, NaN or inf, non-positive durations
and gains all fail with one line that names the field. The choices (laws, resolvers,
...) are :mod:`qpik.names`' Literal types: no implementation is loaded to validate a
file, and tests/test_imports.py checks each against its registry.

One module a part of the file: ``common`` (sizes, the strict base, orientations),
``robot`` (``robot:``, ``start:``), ``reference``, ``control`` (``law:``, ``resolver:``),
``simulation`` (``simulation:``, ``safety:``), ``collision``, ``stack`` (``tasks:``,
``constraints:``), ``task`` (the whole file, reading it, dotted overrides) and ``docs``
(the field table).
"""

from qpik.config.collision import CollisionConfig, ObstacleConfig
from qpik.config.common import MAX_STEPS, MAX_TASK_BYTES
from qpik.config.control import GainConfig, LawConfig, LimitsConfig, NullspaceConfig, ResolverConfig
from qpik.config.docs import field_rows, fields_markdown
from qpik.config.reference import SeedReferenceConfig, WaypointConfig, WaypointsReferenceConfig
from qpik.config.robot import FrameConfig, RobotConfig, StartConfig
from qpik.config.simulation import SafetyConfig, SimulationConfig
from qpik.config.stack import FrameTaskConfig, StackConstraintConfig, StackTaskConfig
from qpik.config.task import (
    ServiceTaskConfig,
    TaskConfig,
    change_resolver,
    load_task_config,
    parse_task_config,
    read_task_dict,
    set_dotted,
)

__all__ = [
    "MAX_STEPS",
    "MAX_TASK_BYTES",
    "CollisionConfig",
    "FrameConfig",
    "FrameTaskConfig",
    "GainConfig",
    "LawConfig",
    "LimitsConfig",
    "NullspaceConfig",
    "ObstacleConfig",
    "ResolverConfig",
    "RobotConfig",
    "SafetyConfig",
    "SeedReferenceConfig",
    "ServiceTaskConfig",
    "SimulationConfig",
    "StackConstraintConfig",
    "StackTaskConfig",
    "StartConfig",
    "TaskConfig",
    "WaypointConfig",
    "WaypointsReferenceConfig",
    "change_resolver",
    "field_rows",
    "fields_markdown",
    "load_task_config",
    "parse_task_config",
    "read_task_dict",
    "set_dotted",
]
