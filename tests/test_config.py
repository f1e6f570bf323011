"""Task configs: the shipped tasks validate; bad input gets one line naming the field."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from qpik import ConfigError, StartError, TaskConfig, load_task, load_task_config, parse_task_config

TASKS = sorted(Path(__file__).resolve().parent.parent.joinpath("tasks").glob("*.yaml"))
SEED = {"type": "seed"}


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_shipped_tasks_validate(path):
    """Every task in tasks/ is a valid config whose name is its file name."""
    cfg = load_task_config(path)
    assert cfg.name == path.stem


BALL = {"name": "ball", "type": "sphere", "size": [0.05], "position": [0.5, 0.0, 1.2]}


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"reference": SEED, "robot": {"model": "ur5"}}, "robot.model"),
        ({"reference": SEED, "law": {"gain": "high"}}, "law.gain"),
        ({"reference": SEED, "law": {"gain": -1.0}}, "law.gain"),
        ({"reference": SEED, "law": {"gain": float("nan")}}, "law.gain"),
        ({"reference": SEED, "law": {"name": "jacobian_transpose"}}, "law.name"),
        ({}, "reference"),
        ({"reference": {"type": "seed", "tfinal": -8.0}}, "reference.tfinal"),
        (
            {
                "reference": {
                    "type": "waypoints",
                    "waypoints": [{"position": [0, 0, 1], "quat": [1, 0, 0, 0]}],
                    "duration": -1,
                }
            },
            "reference.duration",
        ),
        (
            {
                "reference": {
                    "type": "waypoints",
                    "waypoints": [{"position": [0, 0, 1]}],
                    "duration": 1,
                }
            },
            "reference",
        ),
        (
            {"reference": SEED, "resolver": {"name": "dls", "damping": float("inf")}},
            "resolver.damping",
        ),
        (
            {
                "reference": SEED,
                "resolver": {"name": "dls", "nullspace": {"objective": "manipulability"}},
            },
            "resolver",
        ),
        ({"reference": SEED, "solver": "daqp"}, "solver"),
        ({"reference": SEED, "start": {"q": [0, 0], "ik_guess": [0, 0]}}, "start"),
        ({"reference": SEED, "start": {"q": [0.0] * 5}}, "start.q"),
        ({"reference": SEED, "collision": {"minimum_distance": 0.2}}, "collision"),
        ({"reference": SEED, "collision": {"pairs": [["robot"]]}}, "collision.pairs.0"),
        (
            {"reference": SEED, "collision": {"obstacles": [{**BALL, "type": "cone"}]}},
            "collision.obstacles.0.type",
        ),
        (
            {"reference": SEED, "collision": {"obstacles": [{**BALL, "size": [0.1, 0.2]}]}},
            "collision.obstacles[0].size",
        ),
        (
            {"reference": SEED, "collision": {"obstacles": [BALL], "pairs": [["robot", "x"]]}},
            "collision.pairs[0][1]",
        ),
        (
            {"reference": SEED, "collision": {"obstacles": [{**BALL, "name": "floor"}]}},
            "collision.obstacles[0].name",
        ),
        # A feature without what it needs, a field the resolver does not take, and a
        # combination that cannot run: refused, not ignored.
        ({"reference": SEED, "safety": {"collision": True}}, "safety.collision needs"),
        ({"reference": SEED, "resolver": {"name": "pinv", "solver": "osqp"}}, "resolver"),
        ({"reference": SEED, "resolver": {"name": "dls", "limits": {}}}, "resolver"),
        ({"reference": SEED, "resolver": {"name": "inverse", "rcond": 0.1}}, "resolver"),
        (
            {
                "reference": {**SEED, "timing": "adaptive"},
                "resolver": {"name": "qp", "scaling": "direction"},
                "simulation": {"type": "physics"},
            },
            "reference.timing",
        ),
        (
            {"reference": SEED, "safety": {"joint_limit_margin": 3.5}},
            "safety.joint_limit_margin",
        ),
    ],
)
def test_bad_configs_name_the_field(data, field):
    """Unknown robot, wrong type, NaN, missing field, negative duration... each a
    ConfigError of one line that starts with the field."""
    with pytest.raises(ConfigError) as info:
        load_task({"name": "bad", **data})
    message = str(info.value)
    assert "\n" not in message
    assert f"{field}:" in message or f"{field} " in message


def test_start_outside_limits_is_a_start_error():
    """start.q outside the joint limits names the joint, its value and its limits; values
    that look like degrees get a hint."""
    with pytest.raises(StartError, match=r"start\.q: elbow_joint 4 outside \[-3\.142, 3\.142\]"):
        load_task({"name": "x", "reference": SEED, "start": {"q": [0, 0, 4.0, 0, 0, 0]}})
    with pytest.raises(StartError, match="degrees"):
        load_task({"name": "x", "reference": SEED, "start": {"q": [0, -90, 95, 0, 90, 0]}})


def test_unreachable_first_pose_is_a_start_error():
    """A first reference pose out of reach: IK does not converge, a clear StartError."""
    with pytest.raises(StartError, match="out of reach"):
        load_task({"name": "x", "reference": {"type": "seed", "zoffset": 5.0}})


def test_bad_yaml_and_empty_files(tmp_path):
    """Broken YAML names the line; an empty file and a non-mapping say so."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nreference: {type: seed\n")
    with pytest.raises(ConfigError, match="invalid YAML at line"):
        load_task(bad)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ConfigError, match="empty"):
        load_task(empty)
    with pytest.raises(ConfigError, match="mapping"):
        parse_task_config([1, 2, 3])


def test_user_robot_file_relative_to_the_task(tmp_path):
    """robot.model may be an MJCF path relative to the task file; site then required."""
    (tmp_path / "arm.xml").write_text(
        """<mujoco><compiler angle="radian"/><worldbody>
        <body name="l1"><joint name="j1" axis="0 0 1"/><geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
        <body name="l2" pos="0.3 0 0"><joint name="j2" axis="0 0 1"/><geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/>
        <site name="tip" pos="0.3 0 0"/></body></body></worldbody></mujoco>"""
    )
    task = tmp_path / "task.yaml"
    task.write_text("name: planar\nrobot: {model: arm.xml}\nreference: {type: seed}\n")
    with pytest.raises(ConfigError, match="robot.site"):
        load_task(task)
    task.write_text(
        "name: planar\nrobot: {model: arm.xml, site: tip}\nreference: {type: seed}\nstart: {q: [0.1, 0.2]}\n"
        "law: {mask: [1, 1, 0, 0, 0, 0]}\n"  # two joints: two task rows at most
    )
    assert load_task(task).robot.n == 2


def test_overrides_are_validated():
    """Dotted overrides (as the CLI passes them) go through the same validation."""
    task = load_task("ur10_seed", {"law.name": "euler", "law.gain": 5.0})
    assert task.controller.law.name == "euler"
    with pytest.raises(ConfigError, match="resolver.name"):
        load_task("ur10_seed", {"resolver.name": "qr"})


def test_json_schema_names_the_fields():
    """The schema for editors lists the top-level fields."""
    schema = TaskConfig.model_json_schema()
    assert {"robot", "reference", "law", "resolver", "start"} <= set(schema["properties"])


def test_config_choices_are_the_registries():
    """The schema's choices for law, resolver, objective, profile, backend, priority and
    failure policy are exactly the registries' names: registering a law or resolver is
    all it takes to make it a valid config value."""
    from qpik.laws import LAWS
    from qpik.model.objectives import OBJECTIVES
    from qpik.names import FAILURE_POLICIES, PRIORITIES
    from qpik.reference import PROFILES
    from qpik.resolvers import RESOLVERS
    from qpik.resolvers.qp.backends import BACKEND_CHOICES

    defs = TaskConfig.model_json_schema()["$defs"]

    def enum(model: str, field: str) -> list:
        return defs[model]["properties"][field]["enum"]

    assert enum("LawConfig", "name") == list(LAWS)
    assert enum("ResolverConfig", "name") == list(RESOLVERS)
    assert enum("NullspaceConfig", "objective") == list(OBJECTIVES)
    assert enum("WaypointsReferenceConfig", "profile") == list(PROFILES)
    assert enum("ResolverConfig", "backend") == list(BACKEND_CHOICES)
    assert enum("ResolverConfig", "priority") == list(PRIORITIES)
    assert enum("ResolverConfig", "on_failure") == list(FAILURE_POLICIES)


def test_every_resolver_builds_from_its_options(ur10):
    """One controller: each resolver form builds, from a config naming it, a stack of one
    whose resolver is that form (a QP only for ``qp``); the catalogue and the config name
    the same forms, and the fields each takes (``ResolverConfig.FIELDS``, what the CLI's
    flags are checked against) are the config's."""
    from qpik.build import build_controller
    from qpik.resolvers import RESOLVERS
    from qpik.stack import StackController

    for name, form in RESOLVERS.items():
        cfg = parse_task_config({"reference": {"type": "seed"}, "resolver": {"name": name}})
        controller = build_controller(cfg, ur10, 0.01)
        assert isinstance(controller, StackController) and len(controller.tasks) == 1
        assert controller.resolver.name == name and controller.resolver.qp == (name == "qp")
        assert form.name == name
        assert cfg.resolver.FIELDS[name] <= set(type(cfg.resolver).model_fields)
    assert set(RESOLVERS) == set(parse_task_config({"reference": {"type": "seed"}}).resolver.FIELDS)


def test_every_schema_field_has_a_description():
    """qpik schema: each of the task's properties, at every level, is described."""
    schema = TaskConfig.model_json_schema()
    missing = []
    for name, model in {"TaskConfig": schema, **schema["$defs"]}.items():
        for field, prop in model.get("properties", {}).items():
            if not prop.get("description"):
                missing.append(f"{name}.{field}")
    assert not missing, missing


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("reference: {type: seed, tfinal: '8'}", "reference.tfinal"),
        ("reference: {type: seed, tfinal: true}", "reference.tfinal"),
        ("reference: {type: seed}\nlaw: {gain: 1.0e+300}", "law.gain"),
        ("reference: {type: seed, tfinal: 1.0e-300}", "reference.tfinal"),
        ("reference: {type: seed, samples_per_segment: 1000000000}", "samples_per_segment"),
        ("reference: {type: seed, substeps: 1000000000}", "substeps"),
        ("reference: {type: seed}\nresolver: {name: dls, damping: 1.0e+300}", "resolver.damping"),
        (
            "reference: {type: waypoints, dt: 1.0e-9, duration: 1,"
            " waypoints: [{position: [0.5, 0, 1], quat: [1, 0, 0, 0]}]}",
            "reference.dt",
        ),
        (
            "reference: {type: waypoints, duration: 1.0e+300,"
            " waypoints: [{position: [0.5, 0, 1], quat: [1, 0, 0, 0]}]}",
            "reference.duration",
        ),
        (
            "reference: {type: waypoints, duration: 1,"
            " waypoints: [{position: [1.0e+308, 0, 1], quat: [1, 0, 0, 0]}]}",
            "reference.waypoints.0.position",
        ),
        ("reference: {type: seed}\nsimulation: {type: physics, latency: 1000000000}", "latency"),
        ("reference: {type: seed}\nsimulation: {type: physics, seed: -1}", "simulation.seed"),
        ("name: ..\nreference: {type: seed}", "name"),
        ("name: .hidden\nreference: {type: seed}", "name"),
    ],
)
def test_meaningless_values_are_refused_naming_the_field(tmp_path, text, field):
    """Strings and bools for numbers, absurd magnitudes, steps that would not fit, unsafe
    run names: one line naming the field, no warning, no traceback."""
    import warnings

    path = tmp_path / "t.yaml"
    path.write_text(text + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError, match=re.escape(field)) as info:
            load_task(path)
    assert "\n" not in str(info.value)


def test_duplicate_keys_big_files_deep_nesting_and_lists_are_refused(tmp_path):
    """A key given twice, a file over 1 MB, YAML nested thousands deep, a top level that
    is a list: each a one-line ConfigError."""
    cases = {
        "dup.yaml": ("reference: {type: seed}\nname: a\nname: b\n", "duplicate key 'name'"),
        "big.yaml": ("reference: {type: seed}\n" + "#" * 1_100_000 + "\n", "at most 1,000,000"),
        "deep.yaml": ("a: " + "[" * 5000 + "]" * 5000 + "\n", "levels deep at line 1"),
        "deep2.yaml": (
            "reference: {type: seed}\nrobot: {model: ur10, chains: " + "[" * 40 + "]" * 40 + "}\n",
            "robot.chains[0][...]: nested more than 32",
        ),
        "list.yaml": ("- 1\n- 2\n", "a task must be a mapping"),
    }
    for name, (text, message) in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ConfigError, match=re.escape(message)) as info:
            load_task(path)
        assert "\n" not in str(info.value), name


#: The Sawyer stack of tasks/sawyer_stack_qp.yaml, in small.
STACK = {
    "robot": {"model": "sawyer"},
    "reference": {"type": "seed", "zoffset": 0.0},
    "resolver": {"name": "qp"},
    "start": {"ik_guess": [-0.61, -0.06, -0.67, 1.49, -1.77, -0.68, 2.92]},
    "tasks": [
        {"name": "tool", "type": "frame", "target": "path"},
        {"name": "posture", "type": "posture", "target": "start", "gain": 2.0, "priority": 1},
    ],
}


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        ({"reference": {"type": "seed", "max_delay": 1.0}}, "max_delay: applies to timing"),
        (
            {
                "reference": {
                    "type": "waypoints",
                    "duration": 1.0,
                    "accel_fraction": 0.3,
                    "waypoints": [{"position": [0.5, 0, 1.2], "quat": [1, 0, 0, 0]}],
                }
            },
            "accel_fraction: applies to profile 'trapezoidal'",
        ),
        ({"collision": {"obstacles": [{**BALL, "name": "robot"}]}}, "names a geom group"),
        ({"robot": {"model": "ur10", "realtime": "ignore"}}, "robot.realtime is for interface"),
        (
            {
                "robot": {"model": "fr3", "interface": "franka", "address": "127.0.0.1"},
                "simulation": {"type": "physics"},
            },
            "simulation.type: robot.interface franka drives a real arm",
        ),
    ],
)
def test_a_field_that_does_not_apply_is_refused(change, needle):
    """A field the rest of the file makes meaningless (max_delay on a fixed clock,
    accel_fraction off the trapezoidal profile, an obstacle named like a group of geoms,
    libfranka's realtime setting off a Franka, a simulation under a real arm) is one line
    naming it, never ignored."""
    data = {"reference": SEED, **change}
    with pytest.raises(ConfigError) as info:
        load_task(data)
    assert needle in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (
            {
                "constraints": [
                    {"type": "frozen_joints", "joints": [f"right_j{i}" for i in range(7)]}
                ]
            },
            "every joint of the robot is frozen",
        ),
        (
            {"tasks": [STACK["tasks"][0], {**STACK["tasks"][1], "target": [9.0] * 7}]},
            "tasks.posture.target: right_j0 9 outside",
        ),
        (
            {
                "resolver": {"name": "qp", "limits": {"velocity_scale": 0.5}},
                "constraints": [{"type": "joint_limits"}],
            },
            "resolver.limits: the stack's limits are its constraints'",
        ),
    ],
)
def test_a_stack_field_that_could_not_act_is_refused(change, needle):
    """All joints frozen, a posture target outside the joint ranges, resolver.limits beside
    the constraints' own joint_limits: one line naming the field."""
    with pytest.raises(ConfigError) as info:
        load_task({**STACK, **change})
    assert needle in str(info.value), str(info.value)


def test_a_rotation_that_is_not_one_is_refused():
    """Sample.from_pose with 2 I, a reflection or a sheared matrix: InvalidTarget naming
    the rotation; a float32-rounded rotation passes."""
    import numpy as np

    from qpik import Sample
    from qpik.errors import InvalidTarget

    for R in (2 * np.eye(3), np.diag([1.0, 1.0, -1.0]), [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]):
        with pytest.raises(InvalidTarget, match="rotation is not a rotation matrix"):
            Sample.from_pose([0.5, 0, 1], rotation=R)
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], dtype=np.float32)
    assert abs(Sample.from_pose([0.5, 0, 1], rotation=R).quat[0] - np.cos(0.15)) < 1e-6
