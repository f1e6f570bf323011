"""The service driver's modes as controllers, one each, run by a
:class:`~qpik.run.switching.ControllerManager` (the one that runs the switching script):
``start(q, last, t)`` when the mode is entered, ``step(q, qvel, k, t)`` each step.

* ``hold``, ``joints``, ``overrun``: :class:`JointMode`, the joint trajectory controller
  holding where it started or moving to a configuration (quintic, from the measured
  joints and the last command).
* ``pose``, ``task``: :class:`PathMode`, the IK law along a reference from the step it
  starts at (then holding its last sample).
* ``twist``: :class:`TwistMode`, the IK law tracking the twist stream's moving target.
* ``jog``: :class:`JogMode`, joint velocities streamed.
* ``stop``: :class:`StopMode`, the last command shrunk by at most ``decel dt`` a step.
* ``estop``, ``robot_stale``, ``robot_error``: :class:`ZeroMode`, zero velocity.

The IK modes share one :class:`IKCore`: the controller (a ``configure`` replaces it) and
the one bumpless blend (:class:`~qpik.run.switching.BumplessBlend`).
"""

from __future__ import annotations

import numpy as np

from qpik.model.robot import Robot
from qpik.reference import Reference, Sample, Target
from qpik.run.controller_like import ControllerLike
from qpik.run.switching import IK, JOINT_TRAJECTORY, BumplessBlend, JointTrajectoryController
from qpik.service.loop.twist import TwistTarget
from qpik.service.wire.goals import Mode

__all__ = ["IKCore", "JogMode", "JointMode", "PathMode", "StopMode", "TwistMode", "ZeroMode"]


class JointMode:
    """The joint trajectory controller: hold (``aim(None)``) or move to a configuration."""

    kind = JOINT_TRAJECTORY

    def __init__(self, name: str, robot: Robot, hold_gain: float) -> None:
        self.name = Mode(name)
        self.jtc = JointTrajectoryController(name, robot, None, 0.5, hold_gain)
        self.end = 0.0  # [s] when the motion is due to arrive

    def aim(self, target: np.ndarray | None, duration: float = 0.5) -> None:
        """The configuration [rad] to move to (None: hold where it starts) in ``duration`` [s]."""
        self.jtc.target = None if target is None else np.array(target, dtype=float)
        self.jtc.duration = float(duration)

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        self.jtc.start(q, last, t)
        self.end = t + self.jtc.duration

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        return self.jtc.step(q, qvel, k, t)


class IKCore:
    """The IK controller the IK modes share and the bumpless transfer into it.

    Args:
        controller: The IK controller (the task file's stack). n: Joints. tau: [s] the blend's time constant.
    """

    def __init__(self, controller: ControllerLike, n: int, tau: float = 0.05) -> None:
        self.controller = controller
        self.blend = BumplessBlend(n)
        self.tau = float(tau)
        self.ran = False  # whether the law ran this step

    def begin(self, last: np.ndarray, t: float, reset: bool, tau: float | None = None) -> None:
        """Start tracking at ``t`` out of the command ``last`` (bumpless only out of motion:
        from rest the law starts as a batch run does); ``reset``: the controller starts
        anew around ``last`` (entering IK from another mode)."""
        if reset:
            self.controller.reset(last)
        self.tau = self.tau if tau is None else float(tau)
        self.blend.start(last, t, self.tau)

    def step(self, q: np.ndarray, sample: Sample | Target, t: float) -> np.ndarray:
        """The law's command at ``q`` for ``sample`` (a path's or the twist's), blended."""
        qd = self.blend(self.controller.step(q, sample), t)
        self.ran = True
        return qd


class PathMode:
    """The IK law along a reference: sample ``k - k0`` at step ``k`` (then the last)."""

    kind = IK

    def __init__(self, name: str, core: IKCore, dt: float) -> None:
        self.name, self.core, self.dt = Mode(name), core, dt
        self.ref: Reference | None = None
        self.k0 = 0
        self.t_end = 0.0  # [s] the reference's last sample
        self.sample: Sample | None = None  # the last step's

    def track(self, ref: Reference, k: int, t: float) -> None:
        """Follow ``ref`` from step ``k`` (time ``t`` [s])."""
        self.ref, self.k0 = ref, k
        self.t_end = t + (len(ref) - 1) * self.dt

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        """(The driver begins the core: it knows whether the law was running.)"""

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        ref = self.ref
        assert ref is not None  # tracked before it is entered
        self.sample = ref.sample(min(k - self.k0, len(ref) - 1))
        return self.core.step(q, self.sample, t)

    def reference_row(self, k: int, out: np.ndarray) -> bool:
        """Step ``k``'s reference ``[p, quat, twist]`` into ``out`` (13)."""
        ref = self.ref
        if ref is None:
            return False
        j = min(k - self.k0, len(ref) - 1)
        out[:3], out[3:7], out[7:] = ref.position[j], ref.quat[j], ref.twist[j]
        return True


class TwistMode:
    """The IK law tracking the twist stream's target, moved over :attr:`elapsed` a step."""

    kind = IK
    name = Mode.TWIST

    def __init__(self, core: IKCore, twist: TwistTarget, dt: float) -> None:
        self.core, self.twist = core, twist
        self.elapsed = dt  # [s] this step's span (the driver sets it)

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        """(The driver begins the core and the target.)"""

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        target = self.twist.advance(self.core.controller.path_frame, q, self.elapsed)
        return self.core.step(q, target, t)


class JogMode:
    """Joint velocities streamed (MoveIt Servo's joint jog): the last jog's, the joints it
    does not name at 0, until the stream goes silent (the driver's timeout)."""

    kind = JOINT_TRAJECTORY
    name = Mode.JOG

    def __init__(self, n: int) -> None:
        self.velocities = np.zeros(n)  # [rad/s]
        self.seen = 0.0  # [s] of the driver's clock: the last jog

    def take(self, velocities: np.ndarray, now: float) -> None:
        np.copyto(self.velocities, velocities)
        self.seen = now

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        """(The velocities are the stream's.)"""

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        return self.velocities


class StopMode:
    """Decelerate to rest within ``decel`` [rad/s^2]: the last command ``last`` (the
    driver's buffer) shrunk by one scale ``s < 1`` with ``|last| (1 - s) <= decel dt`` on
    every joint, its direction kept."""

    kind = "stop"
    name = Mode.STOP

    def __init__(self, last: np.ndarray, decel: np.ndarray, dt: float) -> None:
        self.last, self.decel, self.dt = last, decel, dt

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        """(It shrinks whatever was sent last.)"""

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        mag = np.abs(self.last)
        s = max(0.0, 1.0 - float(np.min(self.decel * self.dt / np.maximum(mag, 1e-300))))
        if s < 1e-3:
            s = 0.0
        return self.last * s


class ZeroMode:
    """Zero velocity until ``resume`` (an e-stop, a silent or faulted robot)."""

    kind = "zero"

    def __init__(self, name: str, n: int) -> None:
        self.name = Mode(name)
        self._zero = np.zeros(n)

    def start(self, q: np.ndarray, last: np.ndarray, t: float) -> None:
        """(Nothing to plan.)"""

    def step(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        return self._zero
