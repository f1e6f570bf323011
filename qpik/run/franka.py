"""A Franka arm through libfranka as a plant (``robot.interface: franka``).

libfranka's Python binding (pylibfranka, the ``franka`` extra) runs the arm in joint
velocity control through ``ActiveControl``: :meth:`FrankaPlant.wait` is ``readOnce``
(it blocks until the robot's next state, 1 kHz), :meth:`FrankaPlant.apply` is
``writeOnce``. So the robot's clock paces the loop: one command for every state, never
two and never none; a state the loop was too late for shows in ``readOnce``'s duration
and is counted (:attr:`FrankaPlant.missed`).

libfranka's own rate limiter is not in this path: every command is limited against what
the robot received (the state's ``dq_d``), as libfranka's ``limitRate`` does, with an
acceleration cap a late (held) tick cannot turn into a jerk, and inside the braking
curves of the robot's system image and the controller's joint ranges
(:mod:`qpik.run.franka_limits`); what the robot received is accounted state by state,
late and dropped commands counted (:mod:`qpik.run.franka_received`).

The same plant serves ``qpik run --plant franka`` (the task after a joint move to its
start) and ``qpik serve`` (the loop's robot-paced mode). franky-sim, which speaks
libfranka's protocol on MuJoCo, stands in for the arm in the tests.
"""

from __future__ import annotations

import contextlib
from typing import Any

import numpy as np

from qpik._jit import warm_up
from qpik.errors import ConfigError, RobotError, libfranka_reason
from qpik.model.robot import Robot
from qpik.run.franka_connect import CONNECT_TIMEOUT, import_pylibfranka, probe
from qpik.run.franka_limits import (
    FrankaLimits,
    LostCommand,
    SystemImage,
    limit_received,
    lost_default,
)
from qpik.run.franka_received import ReceivedLog
from qpik.run.franka_report import BRAKE_RUN, WARN_RATE, FrankaReport, sent_peaks
from qpik.run.plant import Measurement, PlantBase, move_paced

__all__ = ["BRAKE_RUN", "FRANKA_DT", "WARN_RATE", "FrankaPlant", "warm_franka"]

#: [s] libfranka's control period (1 kHz); the robot sends a state every period.
FRANKA_DT = 0.001
#: [rad] how close the joint move to a task's start must come, and [rad/s] how small its
#: command must have become. (The command, not the measured speed: a joint's measured
#: velocity carries noise of several 0.01 rad/s at rest.)
START_TOL, START_CMD = 2e-3, 0.02


class FrankaPlant(FrankaReport, PlantBase):
    """The arm at ``address``, driven by joint velocity commands every millisecond.

    Args:
        robot: The arm's model (a 7-joint chain with velocity, acceleration and jerk
            limits: ``fr3``). address: The robot's hostname or IP. dt: Control period [s]
            (must be libfranka's 1 ms). realtime: ``"enforce"`` (a real-time kernel, as a
            real arm needs) or ``"ignore"`` (franky-sim). connect_timeout: [s] how long the
            robot may take to answer the connection (:func:`probe`). system_image: Whose
            braking curves the robot checks (:mod:`qpik.run.franka_limits`). lost_command:
            What the robot does at a tick without a new command (``extrapolate``: a real
            FR3; ``hold``: franky-sim; None: :func:`~qpik.run.franka_limits.lost_default`).

    Raises:
        ConfigError: pylibfranka is missing, the period is not 1 ms, or the model lacks
            the limits the robot enforces.
    """

    exact = False
    realtime = True  # the robot keeps moving whatever the loop does
    paced = True  # the robot's states set the loop's period (see PlantBase.paced)
    rest_speed = 0.05  # [rad/s] a Franka's measured joint velocity is noisy at rest
    record_after_apply = True  # its state arrays change only at the next wait()

    def __init__(
        self,
        robot: Robot,
        address: str,
        dt: float,
        realtime: str = "enforce",
        connect_timeout: float = CONNECT_TIMEOUT,
        system_image: SystemImage = "strictest",
        lost_command: LostCommand | None = None,
    ) -> None:
        if abs(dt - FRANKA_DT) > 1e-12:
            raise ConfigError(
                f"control.dt: a Franka runs at 1 kHz, so the period must be 0.001 s, got {dt:g}"
            )
        if robot.n != 7:
            raise ConfigError(f"robot.model: a Franka arm has 7 joints, the model has {robot.n}")
        for name, limit in (("acceleration", robot.a_max), ("jerk", robot.j_max)):
            if not np.all(np.isfinite(limit)):
                raise ConfigError(
                    f"robot.model: interface franka needs the joints' {name} limits in the "
                    "model (qpik:<kind>_limit:<joint> numerics, as robots/fr3.xml has)"
                )
        self._pf = import_pylibfranka()
        self.robot, self.address, self.dt = robot, address, float(dt)
        self.realtime_config = realtime
        self.connect_timeout = float(connect_timeout)  # [s] (see probe)
        #: What the robot checks, and the command kept inside it.
        self.limits = FrankaLimits(
            robot, self.dt, system_image, lost_default(lost_command, realtime)
        )
        #: What the robot received, state by state.
        self.received = ReceivedLog(
            robot.v_max, robot.a_max, robot.j_max, self.dt, bool(self.limits.lost_ticks)
        )
        self._q, self._qvel = np.zeros(7), np.zeros(7)
        self._measurement = Measurement(self._q, self._qvel, self._q)
        self.O_T_EE = np.eye(4)  # the robot's own tool pose at the last state
        self._arm: Any = None  # pylibfranka.Robot
        self._ctrl: Any = None  # its ActiveControl
        self._fresh = False  # a state was read and no command written for it yet
        #: States the loop was too late for (a period with no command of ours), the most
        #: of them in a row, and states read, since control started.
        self.missed = 0
        self.longest_miss = 0
        self.states = 0
        #: [rad] the farthest any joint went past the controller's range (the robot's q).
        self.overshoot = 0.0
        self._warned: str | None = None  # the latched warning on late commands
        #: Raise when :attr:`late_alarm` sounds (a batch run: the run ends, braked); the
        #: service's loop turns it into its own hold instead.
        self.brake_on_late = True
        #: After :meth:`keep_trace`: every state's robot time [s], q [rad], dq_d (the
        #: velocity command as the robot last received it) [rad/s] and O_T_EE, and every
        #: command sent [rad/s], appended per step (for tests and diagnostics; None, the
        #: default, records nothing).
        self.trace: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] | None = None
        self.sent: list[np.ndarray] | None = None
        self._peak = np.zeros(3)  # sent: velocity, acceleration, jerk (see peak)
        self._cmd = np.zeros(7)  # [rad/s] the last command sent
        self._a_cmd = np.zeros(7)  # [rad/s^2] its acceleration, by difference
        self._dq_d = np.zeros(7)
        self._out = np.zeros(7)
        self._zero = np.zeros(7)
        warm_franka(robot, self.limits, self.dt)

    # -- the link ------------------------------------------------------------------
    def connect(self) -> None:
        """Connect to the robot and read its joints (no motion yet).

        Raises:
            RobotError: libfranka cannot connect (no robot at the address, FCI off, a
                version mismatch), or nothing answered within :data:`CONNECT_TIMEOUT`.
        """
        pf = self._pf
        rt = (
            pf.RealtimeConfig.kEnforce
            if self.realtime_config == "enforce"
            else (pf.RealtimeConfig.kIgnore)
        )
        probe(self.address, self.connect_timeout)  # bounded: libfranka's own connect is not
        try:
            self._arm = pf.Robot(self.address, rt)
            self._take(self._arm.read_once())
        except Exception as exc:  # pybind's libfranka exceptions
            self._arm = None
            raise RobotError(f"robot.address {self.address}: {libfranka_reason(exc)}") from None

    def start(self) -> None:
        """Start joint velocity control, from rest.

        Raises:
            RobotError: The robot refuses (a reflex to recover first, user stop pressed).
        """
        if self._arm is None:
            self.connect()
        try:
            self._ctrl = self._arm.start_joint_velocity_control(
                self._pf.ControllerMode.JointImpedance
            )
        except Exception as exc:
            self._ctrl = None
            raise RobotError(libfranka_reason(exc)) from None
        self.received.reset()
        self._cmd[:] = 0.0
        self._a_cmd[:] = 0.0
        self._fresh = False

    def recover(self) -> None:
        """libfranka's automatic error recovery, then control again (``resume``)."""
        self._ctrl = None
        try:
            if self._arm is not None:
                self._arm.automatic_error_recovery()
        except Exception:  # the link itself is gone (a restarted robot): connect anew
            self._arm = None
        if self._arm is None:
            self.connect()
            arm: Any = self._arm  # connected (connect raises otherwise)
            try:
                arm.automatic_error_recovery()
            except Exception as exc:
                raise RobotError(libfranka_reason(exc)) from None
        self.start()

    def keep_trace(self) -> None:
        """Start recording :attr:`trace` and :attr:`sent` (empty lists)."""
        self.trace, self.sent = [], []

    # -- each step -----------------------------------------------------------------
    def _take(self, state: Any) -> None:
        self._q[:] = state.q
        self._qvel[:] = state.dq
        self._dq_d[:] = state.dq_d
        self.O_T_EE[:] = np.asarray(state.O_T_EE).reshape(4, 4).T  # column-major
        t = state.time.to_sec()
        rec = self.received
        rec.state(t, self._dq_d, float(state.control_command_success_rate))
        lim = self.limits
        over = max(float(np.max(self._q - lim.q_hi)), float(np.max(lim.q_lo - self._q)))
        self.overshoot = max(self.overshoot, over)
        if not self._warned and rec.full and min(rec.rate, rec.robot_rate_min) < WARN_RATE:
            self._warned = (
                f"late commands: the robot received {min(rec.rate, rec.robot_rate_min):.0%} of "
                f"the last 100 on time (warned under {WARN_RATE:.0%})"
            )
        if self.trace is not None:
            self.trace.append((t, self._q.copy(), self._dq_d.copy(), self.O_T_EE.copy()))

    def wait(self) -> int:
        """Block until the robot's next state; return how many states came in between
        that no command answered (0 when the loop keeps up).

        Raises:
            RobotError: The robot stopped the motion (a reflex, a discontinuity) or the
                link failed.
        """
        try:
            state, duration = self._ctrl.readOnce()
        except Exception as exc:
            self._ctrl = None
            raise RobotError(libfranka_reason(exc)) from None
        self._take(state)
        self.states += 1
        missed = max(round(duration.to_sec() / self.dt) - 1, 0) if self.states > 1 else 0
        if missed:  # states the loop did not answer (the robot held or extrapolated)
            self.missed += missed
            self.longest_miss = max(self.longest_miss, missed)
        self._fresh = True
        return missed

    def measure(self) -> Measurement:
        if not self._fresh and self._ctrl is not None:  # after a fault: the last state
            self.wait()
        return self._measurement

    def limit(self, qd: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
        """The command to send for ``qd`` [rad/s] with the joints at ``q`` [rad] (default:
        the last state's): limited against what the robot received (:attr:`received`),
        inside the bounds of :attr:`limits` one period ahead, a non-finite ``qd`` taken as
        a stop; the sent peaks updated. A buffer, overwritten by the next call."""
        u = qd if np.all(np.isfinite(qd)) else self._zero
        lim, rec, r = self.limits, self.received, self.robot
        lo, hi = lim.bounds(self._q if q is None else q, rec.v, rec.delay)
        limit_received(
            u,
            rec.v,
            rec.pred,
            rec.n_pred,
            rec.flight,
            rec.n_flight,
            lo,
            hi,
            lim.rate,
            lim.a_max,
            lim.a_cap,
            lim.j_max,
            self.dt,
            lim.lost_ticks,
            self._out,
        )
        sent_peaks(
            self._out, self._cmd, self._a_cmd, r.v_max, r.a_max, r.j_max, self.dt, self._peak
        )
        return self._out

    def _write(self, cmd: np.ndarray, finished: bool = False) -> None:
        """``writeOnce`` of ``cmd`` (ending the motion with ``finished``), accounted."""
        out = self._pf.JointVelocities(cmd)
        if finished:
            out.motion_finished = True
        try:
            self._ctrl.writeOnce(out)
        except Exception as exc:
            self._ctrl = None
            raise RobotError(libfranka_reason(exc)) from None
        self._fresh = False
        self.received.sent(cmd)
        if self.sent is not None:
            self.sent.append(cmd.copy())

    def apply(self, qd: np.ndarray, k: int) -> None:
        """Send ``qd`` [rad/s] as the answer to the last state, through :meth:`limit`."""
        if self._ctrl is None:  # control ended (a fault): nothing to answer
            return
        self._write(self.limit(qd))
        if self.brake_on_late:
            alarm = self.late_alarm
            if alarm is not None:
                raise RobotError(alarm)

    @property
    def at_rest(self) -> bool:
        """Whether the robot holds a zero command at zero acceleration (the last state's
        ``dq_d``, and nothing else in flight)."""
        rec = self.received
        still = np.max(np.abs(rec.v)) <= 1e-6 and np.max(np.abs(rec.a)) <= 1e-3
        return bool(still and not rec.in_flight and not np.any(self._cmd))

    # -- whole motions -------------------------------------------------------------
    def move_to(self, q_goal: np.ndarray, max_s: float = 60.0) -> int:
        """Move to ``q_goal`` [rad] along a quintic timed by half of the arm's limits (the
        acceleration's is qpik's cap, see :mod:`~qpik.run.franka_limits`), then come to
        rest there; return the steps it took (:func:`~qpik.run.plant.move_paced`).

        Raises:
            RobotError: The robot faulted, or the arm did not settle within ``max_s``.
        """
        return move_paced(
            self,
            self.robot,
            q_goal,
            self.limits.a_cap,
            lambda: self._cmd,
            max_s,
            START_TOL,
            START_CMD,
        )

    def stop(self, max_s: float = 5.0) -> None:
        """Brake to rest within the limits, then end the motion (``motion_finished``) on a
        command of exactly zero."""
        if self._ctrl is None:
            return
        for k in range(round(max_s / self.dt)):
            self.measure()
            if self.at_rest:
                break
            self.apply(self._zero, k)
        try:
            self.measure()
            cmd = self.limit(self._zero)
            if np.max(np.abs(cmd)) <= 1e-6:  # rest reached: the last command is 0 exactly
                cmd[:] = 0.0
            self._write(cmd, finished=True)
        except Exception:  # the motion had ended already: nothing more to send
            self._ctrl = None
            return
        self._ctrl = None

    def close(self) -> None:
        """Stop (if moving) and drop the link."""
        with contextlib.suppress(RobotError):
            self.stop()
        self._arm = None

    def final_q(self) -> np.ndarray:
        return self._q.copy()

    def record(self) -> None:
        return None


def warm_franka(robot: Robot, lim: FrankaLimits, dt: float) -> None:
    """Compile (or load) the kernels a Franka plant runs each state: the command limited
    against what the robot received, and the sent command's peaks (no connection needed:
    :mod:`qpik.warm` calls it ahead of time)."""
    z, rows = np.zeros(7), np.zeros((2, 7))
    warm_up(
        limit_received,
        z,
        z,
        rows,
        1,
        rows,
        1,
        -lim.v_max,
        lim.v_max,
        lim.rate,
        lim.a_max,
        lim.a_cap,
        lim.j_max,
        dt,
        1,
        np.zeros(7),
    )
    warm_up(
        sent_peaks, z, z.copy(), z.copy(), robot.v_max, robot.a_max, robot.j_max, dt, np.zeros(3)
    )
