"""What a Franka received: each state's ``dq_d`` (the command the robot applied at that
tick) against the commands sent, so that late and dropped commands are counted and the
velocity, acceleration and jerk peaks are those the robot saw, not only those qpik sent.

A command is sent in answer to a state. It is **on time** when the next state shows it in
``dq_d``, **late** when it does not (the robot held the command before it for that tick:
franky-sim holds, a real FR3 extrapolates at constant acceleration); of the late ones,
**dropped** are those no state ever shows (a newer one came first). That is what a
recorder of the states and the commands written sees, tick by tick; a command equal to
the one the robot has is not counted (holding it looks the same). The success rate is
the share of the last 100 commands on time, beside the robot's own
``control_command_success_rate`` (franky-sim reports 1.0 whatever happens).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from qpik._jit import kernel, warm_up

__all__ = [
    "DELAY_MEMORY",
    "EQUAL",
    "FLIGHT",
    "WINDOW",
    "ReceivedLog",
    "shown_at",
    "take_received",
    "within",
]

#: [rad/s] two commands closer than this on every joint are the same (the wire carries
#: float32: 1e-7 relative, and a few rad/s at most).
EQUAL = 1e-5
#: Commands in the success rate's window (libfranka's: the last 100).
WINDOW = 100
#: Commands kept in flight at most (a robot that shows none of 16 in a row stops itself
#: at 20; the oldest is then taken as dropped).
FLIGHT = 16
#: [ticks] how long the link's longest delay is kept (:attr:`ReceivedLog.delay`): a link
#: that was slow a moment ago is taken as slow for the next 2 s.
DELAY_MEMORY = 2000


class ReceivedLog:
    """The commands a Franka received, state by state (see the module docstring), and what
    the robot may still do with the ones in flight: :attr:`flight` (the commands sent and
    not shown in ``dq_d`` yet, oldest first) and :attr:`pred` (what ``dq_d`` may have been
    the tick before the last state), the sets :func:`~qpik.run.franka_limits.limit_received`
    keeps the next command against. Preallocated: nothing is allocated per state.

    Args:
        v_max, a_max, j_max: The robot's limits [rad/s, rad/s^2, rad/s^3] (its own, not
            qpik's margined ones: a peak of 1 is the limit).
        dt: [s] the robot's period.
        extrapolate: The robot extrapolates a lost command at constant acceleration (a
            real FR3): then a command equal to what it has is in flight all the same (a
            robot that holds does the same whether it comes or not; one that extrapolates
            does not), for the limiter to keep the limits after it.
    """

    def __init__(
        self,
        v_max: np.ndarray,
        a_max: np.ndarray,
        j_max: np.ndarray,
        dt: float,
        extrapolate: bool = False,
    ):
        self.v_max, self.a_max, self.j_max = (
            np.asarray(x, dtype=float) for x in (v_max, a_max, j_max)
        )
        self.dt = float(dt)
        self.extrapolate = bool(extrapolate)
        n = len(self.v_max)
        #: [rad/s] the command the robot applied at the last state read, and
        #: [rad/s^2] the acceleration it saw there (valid where :attr:`known`).
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        self.known = False  # the state before the last was read too (a from two dq_d)
        self._t: float | None = None  # [s] the robot's time at the last state
        #: [rad/s] the commands in flight, oldest first (rows ``:n_flight``): sent, not
        #: shown in ``dq_d`` yet; the robot applies them in order, any of them, or none.
        self.flight = np.zeros((FLIGHT, n))
        self.n_flight = 0
        self._sent_at = np.zeros(FLIGHT, dtype=np.int64)  # the tick each answered
        self._unjudged = np.zeros(FLIGHT, dtype=bool)  # on time or late: not judged yet
        #: [rad/s] what ``dq_d`` may have been the tick before the last state (rows
        #: ``:n_pred``): that state's before it when it was read, else any value the robot
        #: may have passed through since the state before.
        self.pred = np.zeros((FLIGHT + 1, n))
        self.n_pred = 0
        self._recent: deque[bool] = deque(maxlen=WINDOW)  # on time, per command judged
        self._tick = 0  # the robot's tick of the last state (its time / dt)
        self.on_time = self.late = self.dropped = 0
        self.late_run = 0  # ticks in a row without a command on time (the longest: worst_run)
        self.worst_run = 0
        self.rate_min = 1.0  # the lowest success rate over a full window
        self.peak = np.zeros(3)  # received velocity, acceleration, jerk, as limit fractions
        self.robot_rate_min = 1.0  # the robot's own control_command_success_rate, lowest
        #: [ticks] the longest a command took from the state it answered to the state that
        #: shows it (1: on time), or has been in flight so far, over the last
        #: :data:`DELAY_MEMORY` ticks: the robot applies the commands this much late, so a
        #: limiter that may change the command by ``a T`` from what the robot has changes
        #: the robot's velocity by only ``a T / delay`` per tick (the braking it can count
        #: on, :meth:`~qpik.run.franka_limits.FrankaLimits.bounds`).
        self.delay = 1
        self._delay_at = 0  # the tick it was seen
        self.worst_delay = 1  # [ticks] the longest delay of the session
        warm_up(
            take_received,
            self.v.copy(),
            self.v.copy(),
            self.a.copy(),
            1,
            True,
            self.peak.copy(),
            self.v_max,
            self.a_max,
            self.j_max,
            self.dt,
        )
        warm_up(within, self.v, self.v, EQUAL)
        warm_up(shown_at, self.flight, 0, self.v, EQUAL)

    def reset(self) -> None:
        """Forget the link's history (a new control session starts at rest)."""
        self.v[:] = 0.0
        self.a[:] = 0.0
        self.known = False
        self._t = None
        self.n_flight = self.n_pred = 0
        self.delay = 1

    @property
    def in_flight(self) -> bool:
        """Whether a command sent has not shown in ``dq_d`` yet (it may still be applied,
        after or instead of the robot's own)."""
        return self.n_flight > 0

    @property
    def full(self) -> bool:
        """Whether the rate's window holds :data:`WINDOW` commands (a rate of fewer says
        little: one late of three is not a link going bad)."""
        return len(self._recent) == WINDOW

    @property
    def rate(self) -> float:
        """The share of the last :data:`WINDOW` commands that came on time (1 before any)."""
        return sum(self._recent) / len(self._recent) if self._recent else 1.0

    def state(self, time: float, dq_d: np.ndarray, robot_rate: float) -> None:
        """Take a state: the robot's ``time`` [s], its ``dq_d`` [rad/s] and its
        ``control_command_success_rate``."""
        tick = round(time / self.dt)
        first = self._t is None
        gap = tick - self._tick if not first else 0
        self._t, self._tick = time, tick
        if robot_rate < self.robot_rate_min:
            self.robot_rate_min = float(robot_rate)
        shown = shown_at(self.flight, self.n_flight, dq_d, EQUAL)  # -1: none in flight
        # Before this state: the state before when read (gap 1), else the robot held the
        # last one read or passed through the commands up to the one it shows (it applies
        # them in order); the first state: at rest.
        self.pred[0] = dq_d if first else self.v
        self.n_pred = 1
        if gap > 1 and shown >= 0:
            self.pred[1 : shown + 2] = self.flight[: shown + 1]
            self.n_pred = shown + 2
        self.known = take_received(
            dq_d,
            self.v,
            self.a,
            gap,
            self.known,
            self.peak,
            self.v_max,
            self.a_max,
            self.j_max,
            self.dt,
        )
        for _ in range(min(gap - 1, WINDOW)):  # ticks no command of ours answered
            self._miss(True)
        self._judge(tick, shown)

    def _judge(self, tick: int, shown: int) -> None:
        """Judge the commands sent before this state (on time: it shows them), and take
        the one it shows, ``shown`` (-1: none), out of flight with those sent before it
        (never applied: dropped)."""
        for k in range(self.n_flight):
            if self._unjudged[k] and self._sent_at[k] < tick:
                on_time = within(self.flight[k], self.v, EQUAL)
                self.on_time += on_time
                self.late += not on_time
                self._miss(not on_time)
                self._unjudged[k] = False
        age = tick - self._sent_at[shown] if shown >= 0 else 1
        if shown >= 0:
            self.dropped += shown
            self._pop(shown + 1)
        if self.n_flight:  # the oldest still in flight: late this long already
            age = max(age, tick - self._sent_at[0] + 1)
        if age >= self.delay or tick - self._delay_at > DELAY_MEMORY:
            self.delay, self._delay_at = max(int(age), 1), tick
            self.worst_delay = max(self.worst_delay, self.delay)

    def _pop(self, k: int) -> None:
        """Take the ``k`` oldest commands out of flight."""
        m = self.n_flight - k
        for rows in (self.flight, self._sent_at, self._unjudged):
            rows[:m] = rows[k : k + m]
        self.n_flight = m

    def _miss(self, missed: bool) -> None:
        """One command judged (or one tick no command answered): the rate's window and
        the run of misses."""
        self._recent.append(not missed)
        self.late_run = self.late_run + 1 if missed else 0
        self.worst_run = max(self.worst_run, self.late_run)
        if missed and self.full:
            self.rate_min = min(self.rate_min, self.rate)

    def sent(self, cmd: np.ndarray) -> None:
        """A command was sent in answer to the last state (judged at the next state)."""
        same = within(cmd, self.v, EQUAL)  # what the robot has: a hold looks alike
        if same and not self.n_flight and not self.extrapolate:
            return
        if self.n_flight == FLIGHT:  # never shown: dropped (a link this bad faults)
            self._pop(1)
            self.dropped += 1
        k = self.n_flight
        self.flight[k] = cmd  # (in flight all the same, behind the one before)
        self._sent_at[k] = self._tick
        self._unjudged[k] = not same
        self.n_flight = k + 1

    def report(self) -> dict:
        """The counts and the received peaks, for the summary and the state stream."""
        v, a, j = (float(x) for x in self.peak)
        return {
            "on_time": self.on_time,
            "late": self.late,
            "dropped": self.dropped,
            "success_rate": self.rate,
            "success_rate_min": self.rate_min,
            "longest_late_run": self.worst_run,
            "delay": self.delay,
            "longest_delay": self.worst_delay,
            "robot_success_rate_min": self.robot_rate_min,
            "received_peak": {"velocity": v, "acceleration": a, "jerk": j},
        }


@kernel
def take_received(
    dq_d: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    gap: int,
    known: bool,
    peak: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    j_max: np.ndarray,
    dt: float,
) -> bool:
    """A state's ``dq_d`` [rad/s] ``gap`` ticks after the last one read (velocity ``v``,
    acceleration ``a``, ``known`` if that one's ``a`` was measured), in place: ``a`` the
    acceleration the robot saw at this tick (from two ``dq_d`` one tick apart; 0 after a
    gap: unknown), ``v = dq_d``, ``peak`` (velocity, acceleration, jerk as fractions of the
    limits) raised; whether ``a`` is measured."""
    now = gap == 1
    for i in range(v.shape[0]):
        a_new = (dq_d[i] - v[i]) / dt if now else 0.0
        if now:
            peak[1] = max(peak[1], abs(a_new) / a_max[i])
            if known:
                peak[2] = max(peak[2], abs(a_new - a[i]) / (dt * j_max[i]))
        a[i] = a_new
        v[i] = dq_d[i]
        peak[0] = max(peak[0], abs(dq_d[i]) / v_max[i])
    return now


@kernel
def within(x: np.ndarray, y: np.ndarray, tol: float) -> bool:
    """Whether ``|x - y| <= tol`` on every element."""
    for i in range(x.shape[0]):  # noqa: SIM110 (a loop numba compiles)
        if abs(x[i] - y[i]) > tol:
            return False
    return True


@kernel
def shown_at(flight: np.ndarray, n: int, v: np.ndarray, tol: float) -> int:
    """The first of the ``n`` commands in ``flight`` within ``tol`` of ``v`` on every joint
    (-1: none)."""
    for k in range(n):
        if within(flight[k], v, tol):
            return k
    return -1
