"""The controller's Python API with wrong arguments: a qpik error that names the argument,
never a numpy broadcast error, a numba typing error or an attribute error."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import make_robot

import qpik
from qpik import LAWS, Controller, Gains, Sample, Target, one_task
from qpik.errors import ConfigError, InvalidArgument, InvalidTarget, QpikError


@pytest.fixture(scope="module")
def controller() -> Controller:
    robot = make_robot("ur10")
    return one_task(robot, LAWS["quaternion"](robot, Gains.of(10.0, 10.0)), 0.01, "qp")


Q = np.array([0.1, -1.4, 1.4, -1.5, -1.5, 0.2])  # [rad]


@pytest.mark.parametrize(
    ("q", "match"),
    [
        (Q[:5], r"q must be 6 joint positions.*shape \(5,\)"),
        (Q.reshape(1, 6), r"q must be 6 joint positions.*shape \(1, 6\)"),
        ("joints", "q must be 6 joint positions.*got str"),
    ],
)
def test_a_wrong_joint_vector_is_named(controller, q, match):
    """q of the wrong shape or type: InvalidArgument naming q and the shape it needs."""
    p, quat = controller.robot.fk(Q)
    with pytest.raises(InvalidArgument, match=match):
        controller.step(q, Sample.from_pose(p, quat))


@pytest.mark.parametrize("target", [None, "pose", (0.5, 0.0, 1.0)])
def test_a_wrong_target_is_named(controller, target):
    """A target that is not a Sample or Target: InvalidTarget naming what it needs."""
    with pytest.raises(InvalidTarget, match="qpik.Sample or qpik.Target"):
        controller.step(Q, target)


def test_the_controller_still_steps_after_a_refused_call(controller):
    """A refused call leaves nothing behind: the next good step gives the command a fresh
    controller gives."""
    p, quat = controller.robot.fk(Q + 0.05)
    sample = Sample.from_pose(p, quat)
    with pytest.raises(QpikError):
        controller.step(Q[:5], sample)
    robot = make_robot("ur10")
    fresh = one_task(robot, LAWS["quaternion"](robot, Gains.of(10.0, 10.0)), 0.01, "qp")
    np.testing.assert_allclose(controller.step(Q, sample), fresh.step(Q, sample), atol=1e-12)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: Target([0, 0, 1], "wxyz"), InvalidTarget, "Target.quat: numbers"),
        (lambda: Target([0, 0, "up"], [1, 0, 0, 0]), InvalidTarget, "Target.position"),
        (
            lambda: Sample.from_pose([0, 0, 1], rotation=np.eye(2)),
            InvalidTarget,
            "rotation must have shape",
        ),
        (lambda: Sample.from_pose([0, 0, 1], quat="wxyz"), InvalidTarget, "quat must be numbers"),
        (lambda: Gains.of(np.nan, 10.0), ConfigError, "Gains.position: finite non-negative"),
        (lambda: Gains.of(10.0, [1.0, 2.0]), ConfigError, "Gains.orientation: one number or three"),
        (lambda: Gains.of(-1.0, 10.0), ConfigError, "Gains.position"),
        (
            lambda: qpik.Reference.constant([0, 0], [1, 0, 0, 0], 5, 0.01),
            InvalidTarget,
            "position must have shape",
        ),
        (
            lambda: qpik.Reference.constant([0, 0, 1], [1, 0, 0, 0], 5, -0.01),
            InvalidTarget,
            "dt must be a positive",
        ),
        (lambda: qpik.load_task("ur10_seed", ["law.gain=3"]), ConfigError, "overrides: a mapping"),
        (lambda: qpik.Robot(5, "tool0"), qpik.RobotModelError, "model must be a file path"),
    ],
)
def test_bad_values_for_the_api_objects_are_named(call, error, match):
    """Targets, samples, references, gains, overrides and robots built from wrong values:
    a qpik error naming the field."""
    with pytest.raises(error, match=match):
        call()


def test_the_building_blocks_name_what_they_were_given(controller):
    """A law without Gains, a stack of one with a time step that is not one, a robot or
    law that is not one, a controller of the wrong parts, and FK of a joint vector of the
    wrong size: each named."""
    robot = controller.robot
    with pytest.raises(InvalidArgument, match="gains must be a qpik.Gains"):
        LAWS["quaternion"](robot, None)
    for dt in ("fast", -1.0, float("nan")):
        with pytest.raises(InvalidArgument, match="dt must be a positive time step"):
            one_task(robot, controller.law, dt)
    with pytest.raises(InvalidArgument, match="one_task: robot must be a qpik.Robot"):
        one_task(None, controller.law, 0.01)
    with pytest.raises(InvalidArgument, match="one_task: law must be a qpik.Law"):
        one_task(robot, "quaternion", 0.01)
    with pytest.raises(InvalidArgument, match="resolver must be a qpik.stack.StackResolver"):
        Controller(robot, controller.law)
    with pytest.raises(InvalidArgument, match="Robot.update: q must be 6 joint positions"):
        robot.fk(np.zeros(3))


def test_follow_names_a_reference_that_is_not_one(controller):
    """qpik.follow(controller, 'ur10_seed', q): the reference must be a Reference (the
    message says how to get one); a q0 of the wrong size is named too."""
    with pytest.raises(InvalidArgument, match="reference must be a qpik.Reference.*got str"):
        qpik.follow(controller, "ur10_seed", Q)
    ref = qpik.load_task("ur10_seed").reference
    with pytest.raises(InvalidArgument, match="q0 must be 6 finite joint positions"):
        qpik.follow(controller, ref, Q[:3])
    with pytest.raises(InvalidArgument, match="controller must be a qpik.Controller"):
        qpik.follow("controller", ref, Q)


def test_a_joint_vector_of_another_float_kind_steps_as_its_float64_copy(controller):
    """q as float32 (or big-endian float64): the step is that of its float64 copy (the same
    command, no error, no new compiled form of the step), and the caller's array is left
    as it was."""
    from qpik.stack import _step

    p, quat = controller.robot.fk(Q + 0.05)
    sample = Sample.from_pose(p, quat)
    controller.step(Q, sample)  # (the float64 form, compiled or loaded)
    forms = len(getattr(_step.stack_step, "signatures", ()))
    for q in (Q.astype(np.float32), Q.astype(">f8")):
        before = q.copy()
        controller.reset()
        got = controller.step(q, sample).copy()
        controller.reset()
        want = controller.step(q.astype(np.float64), sample).copy()
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(q, before)
    assert len(getattr(_step.stack_step, "signatures", ())) == forms
