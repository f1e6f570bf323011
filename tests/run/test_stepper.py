"""The one control loop: the stepper drives any driver against any plant, and records."""

from __future__ import annotations

import numpy as np
import pytest
from robotkit import make_robot

from qpik import (
    LAWS,
    Gains,
    KinematicPlant,
    Measurement,
    Plant,
    Reference,
    Stepper,
    Tracking,
    follow,
    load_task,
    one_task,
)
from qpik.errors import ControlError
from qpik.record import StepLog
from qpik.stack import StackRecord


def _controller(robot, resolver="pinv", dt=0.01):
    law = LAWS["quaternion"](robot, Gains.of(10.0, 10.0))
    return one_task(robot, law, dt, resolver)


def _target(robot, steps=50, dt=0.01):
    q = robot.q_home() + 0.3
    return Reference.constant(*robot.fk(q), steps, dt)


def test_kinematic_stepper_is_the_hand_written_loop():
    """Stepper + KinematicPlant gives exactly q_{k+1} = q_k + q_dot_k dt with the
    controller's own commands (Eq. 2 integrated by Euler)."""
    robot = make_robot("sawyer")
    ref = _target(robot)
    q0 = robot.q_home() + 0.1
    out = follow(_controller(robot), ref, q0)
    ctrl = _controller(robot)
    q = q0.copy()
    for k in range(len(ref)):
        np.testing.assert_array_equal(out.q[k], q)
        qd = ctrl.step(q, ref.sample(k))
        np.testing.assert_array_equal(out.qd[k], qd)
        q = q + qd * ref.dt
    np.testing.assert_array_equal(out.q_final, q)


class LaggingPlant:
    """A plant of the test's own: the joints follow the command through a first-order
    lag (time constant tau), measured exactly. Nothing in the stepper knows it."""

    exact = True

    def __init__(self, q0, dt, tau=0.05):
        self.q, self.v, self.dt, self.tau = np.array(q0, float), np.zeros(len(q0)), dt, tau
        self.applied = []

    def measure(self):
        return Measurement(self.q.copy(), self.v.copy(), self.q.copy())

    def apply(self, qd, k):
        self.applied.append(k)
        self.v += (qd - self.v) * (self.dt / self.tau)
        self.q += self.v * self.dt

    def final_q(self):
        return self.q.copy()

    def record(self):
        return None


def test_any_plant_slots_in():
    """A plant written outside qpik (the Plant protocol) runs under the same stepper: one
    apply per step in order, the recorded joints are the plant's, and the closed loop
    still converges on the target."""
    robot = make_robot("ur10")
    ref = _target(robot, steps=400)
    plant = LaggingPlant(robot.q_home(), ref.dt)
    assert isinstance(plant, Plant)
    ctrl = _controller(robot, "qp", ref.dt)
    stepper = Stepper(robot, Tracking(ctrl, ref), plant, StepLog(len(ref), robot.n))
    out = stepper.run(len(ref), ref)
    assert plant.applied == list(range(len(ref)))
    np.testing.assert_array_equal(out.q_final, plant.q)
    assert out.e_pos[-1] < 1e-3 and out.e_pos[-1] < 0.01 * out.e_pos[0]
    assert isinstance(out.qp, StackRecord)  # the resolver's diagnostics, recorded


def test_stepper_without_a_log_just_steps():
    """With no log (as a service runs it) each step returns the command and the plant
    moves; nothing is recorded."""
    robot = make_robot("ur10")
    ref = _target(robot)
    plant = KinematicPlant(robot.q_home(), ref.dt)
    stepper = Stepper(robot, Tracking(_controller(robot), ref), plant)
    stepper.reset()
    q_before = plant.q.copy()
    qd = stepper.step(0).copy()
    np.testing.assert_allclose(plant.q, q_before + qd * ref.dt, rtol=0, atol=1e-15)
    assert stepper.log is None and stepper.last_command is not None


def test_a_failed_step_names_its_step_and_time():
    """A ControlError inside a step is re-raised with the step and its time."""
    robot = make_robot("ur10")
    ref = _target(robot, steps=10)

    class Boom:
        controller = None

        def reset(self):
            pass

        def update(self, q, qvel, k, t, period):
            if k == 3:
                raise ControlError("singular")
            return np.zeros(robot.n)

        def problem(self):
            return None

    stepper = Stepper(robot, Boom(), KinematicPlant(robot.q_home(), ref.dt), StepLog(10, 6))
    with pytest.raises(ControlError, match=r"step 3 \(t=0\.0300 s\): singular"):
        stepper.run(10, ref)


def test_physics_runs_go_through_the_same_stepper():
    """A physics task and its kinematic twin run the same controller: the commands differ
    only by what the plants do (the first command, at the same start, is identical)."""
    phys = load_task("ur10_seed", {"simulation.type": "physics"}).run()
    kin = load_task("ur10_seed").run()
    np.testing.assert_array_equal(phys.qd[0], kin.qd[0])
    assert phys.physics is not None and kin.physics is None
