"""What a Franka checks of every command it receives, and the command qpik sends so that
the robot never finds one outside: joint velocity, acceleration and jerk limits, the
position-dependent velocity limits (the braking curves) of the robot's system image, and
the joint ranges the controller enforces.

**Against what the robot received.** Each command is limited against the robot state's
``dq_d``, the command the robot last applied, as libfranka's ``limitRate`` does (it takes
``dq_d`` and ``ddq_d``), never against the last command sent: when a command arrives late
the robot has held the old one, and the next command must start from there, or the robot
sees two steps' change at once. The acceleration the robot saw is the difference of two
consecutive ``dq_d`` (franky-sim keeps reporting the last ``ddq_d`` through a held tick);
where the state before was not read, the robot may have passed through any command up
to the one it shows. While commands sent have not shown in ``dq_d`` yet (in flight), the
robot may apply any of them next, in the order sent, skipping the others: the next
command keeps the limits after every one of them, reached from every value before it
(:func:`limit_received`), so that whatever the robot applies stays inside the limits.

**Why the acceleration is capped.** A held tick drops the acceleration the robot sees
from ``a`` to 0 at once: a jerk of ``a / T``. franky-sim holds a late command; libfranka's
documentation says a real FR3 extrapolates it ("if a motion generator command packet is
dropped, the robot takes the previous waypoints and performs a linear extrapolation (keep
acceleration constant and integrate) for the missed time step",
docs/system_requirements.rst; ``rate_limiting.h``: "FCI assumes a constant acceleration
model"), and stops after 20 in a row. What the robot does with a lost command is
``robot.lost_command``:

* ``hold`` (franky-sim, the default with ``robot.realtime`` ignore): ``|a| <= j_max T``
  (FR3: 5000 rad/s^3 x 1 ms = 5 rad/s^2, half its 10 rad/s^2 limit), times the margin.
  Then the held tick keeps the jerk limit, and so does the late command when it comes
  (from acceleration 0 to at most ``j_max T``).
* ``extrapolate`` (a real FR3, the default with ``robot.realtime`` enforce): the lost tick
  has no jerk, and the velocity moves ``a T`` on (the velocity bounds keep ``a_cap T``
  from the limits for it). The command after it brings the acceleration from ``a`` to
  ``a' - a``: a jerk of ``(a' - 2 a) / T``. So each command also keeps the jerk limit
  after every value the robot may have extrapolated one tick (:func:`limit_received`),
  and the cap is ``j_max T / 2`` (2.5 rad/s^2 on an FR3): from ``a = a_cap`` the window
  after an extrapolated tick still reaches ``a' = 0``, so the robot can always be
  slowed, and a hold is inside both. With the cap at ``j_max T`` that window would leave
  no way to lower the acceleration; libfranka's own ``limitRate`` has that exposure,
  twice the jerk limit on one lost command. Two lost in a row are not kept (simulated
  links with them saw up to 2.45x the jerk limit); libfranka expects none on an FR3 with
  a real-time kernel (``kTolNumberPacketsLost = 0``), and the plant warns when the
  success rate falls and brakes and holds before the robot's 20-in-a-row stop
  (:data:`qpik.run.franka.BRAKE_RUN`).

**The braking curves.** Near the end of its range a Franka bounds each joint's velocity
by ``min(v_max, max(0, -offset + sqrt(2 d (q_upper - q))))`` and the mirror below. Which
``(d, offset, q_lower, q_upper)`` it checks depends on its system image (robots/fr3.xml:
``current``, from 5.9.0 on, the robot's own URDF; ``legacy``, libfranka's hard-coded curve
before); ``strictest`` (the default) keeps both. Inside them, qpik's own curve stops each
joint :data:`ROOM` inside the controller's range (the model's joint ranges, narrowed to
where the robot's curves reach zero velocity), at half the deceleration the limiter has: a
limiter that brakes at its limit lags a curve it follows, half keeps the lag inside. On a
link whose commands arrive ``D`` ticks late the limiter brakes the robot ``D`` times more
slowly (each command stays within ``a_cap T`` of every one still in flight), so the curve
counts on ``1 / D`` of that (``D``: the longest delay of the last 2 s, measured by
:class:`~qpik.run.franka_received.ReceivedLog`); with three ticks late and no such
account, joints passed the range by 0.2 rad. Both are read at the joints' position one
period ahead.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from qpik._jit import kernel, warm_up
from qpik.errors import ConfigError
from qpik.model.robot import Robot

__all__ = [
    "LIMIT_TOLERANCE",
    "ROOM",
    "SYSTEM_IMAGES",
    "FrankaLimits",
    "LostCommand",
    "SystemImage",
    "acceleration_cap",
    "curve_bounds",
    "limit_received",
    "lost_default",
    "meet",
]

#: What the robot does at a tick with no new command: extrapolate it at constant
#: acceleration (a real FR3, libfranka's documentation) or hold it (franky-sim).
LostCommand = Literal["extrapolate", "hold"]
#: The braking curves a setting selects: a system image's, or both (the stricter of the
#: two at every position).
SystemImage = Literal["current", "legacy", "strictest"]
SYSTEM_IMAGES: tuple[str, ...] = ("current", "legacy", "strictest")
#: [rad/s] what libfranka keeps from the robot's velocity curve (kLimitEps).
LIMIT_TOLERANCE = 1e-3
#: [rad] how far inside the controller's range qpik's own curve stops the command, for the
#: arm's tracking lag (see FrankaLimits).
ROOM = 0.02


def lost_default(lost_command: LostCommand | None, realtime: str) -> LostCommand:
    """``lost_command`` as given, else what the robot ``realtime`` says it is:
    ``extrapolate`` on a real arm (``enforce``), ``hold`` on a simulator (``ignore``,
    never a real arm: franky-sim holds)."""
    if lost_command is not None:
        return lost_command
    return "extrapolate" if realtime == "enforce" else "hold"


def acceleration_cap(
    a_max: np.ndarray, j_max: np.ndarray, dt: float, lost_command: LostCommand
) -> np.ndarray:
    """[rad/s^2] the cap on a Franka's commanded acceleration, before the margin: ``j_max
    dt`` on a robot that holds a lost command, half that on one that extrapolates it
    (the module docstring), never over ``a_max``."""
    share = 0.5 if lost_command == "extrapolate" else 1.0
    return np.minimum(np.asarray(a_max, dtype=float), share * np.asarray(j_max) * dt)


class FrankaLimits:
    """A Franka's limits as qpik keeps them (see the module docstring).

    Args:
        robot: The arm's model: velocity, acceleration and jerk limits, the joint ranges
            the controller enforces, and the braking curves of its system images.
        dt: [s] the control period (1 ms).
        system_image: Which braking curves the robot checks.
        lost_command: What the robot does at a tick without a new command (the module
            docstring): ``extrapolate`` caps the acceleration at half of ``hold``'s.
        margin: The share of each limit used (0.98: 2 % under it, against rounding).
        room: [rad] how far inside the range qpik's own curve stops the command: the arm
            tracks its command with a lag, and when other joints move fast it can coast
            past where the command stopped (franky-sim: up to 6 mrad, reversing 2.5 m/s
            twists every 50 ms).

    Raises:
        ConfigError: A limit missing, or a system image the model has no curve for.
    """

    def __init__(
        self,
        robot: Robot,
        dt: float,
        system_image: SystemImage = "strictest",
        lost_command: LostCommand = "extrapolate",
        margin: float = 0.98,
        room: float = ROOM,
    ) -> None:
        for name, lim in (("acceleration", robot.a_max), ("jerk", robot.j_max)):
            if not np.all(np.isfinite(lim)) or np.any(lim <= 0):
                raise ConfigError(f"robot.model: a Franka needs the joints' {name} limits")
        self.dt = float(dt)  # [s]
        n = robot.n
        self.v_max = np.asarray(robot.v_max, dtype=float) * margin  # [rad/s]
        self.j_max = np.asarray(robot.j_max, dtype=float) * margin  # [rad/s^3]
        #: [rad/s^2] the acceleration limit (libfranka's window from it) and the cap on
        #: the acceleration sent: a held tick must keep the jerk limit, and so must the
        #: command after an extrapolated one.
        self.a_max = np.asarray(robot.a_max, dtype=float) * margin
        self.lost_command = lost_command
        #: The ticks the robot may extrapolate a value before a command comes
        #: (:func:`limit_received`'s ``lost``).
        self.lost_ticks = 1 if lost_command == "extrapolate" else 0
        self.a_cap = acceleration_cap(robot.a_max, robot.j_max, self.dt, lost_command) * margin
        curves = []
        if system_image in ("current", "strictest") and robot.braking is not None:
            curves.append(robot.braking)
        if system_image in ("legacy", "strictest") and robot.braking_legacy is not None:
            curves.append(robot.braking_legacy)
        if system_image == "legacy" and robot.braking_legacy is None:
            raise ConfigError(
                "robot.system_image: legacy needs the model's qpik:braking_limit_legacy rows"
            )
        self.system_image = system_image
        # The controller's range, narrowed to where each robot curve reaches zero speed.
        lo, hi = robot.q_min.astype(float).copy(), robot.q_max.astype(float).copy()
        for c in curves:
            reach = c[:, 1] ** 2 / (2.0 * c[:, 0])  # [rad] the offset's zero point
            lo = np.maximum(lo, c[:, 2] + reach)
            hi = np.minimum(hi, c[:, 3] - reach)
        #: [rad] the range the commands stop inside (the controller's, narrowed).
        self.q_lo, self.q_hi = lo, hi
        d = self.a_cap.copy()
        for c in curves:
            d = np.minimum(d, c[:, 0])
        #: [rad/s^2] the deceleration qpik's own curve counts on, per joint, while every
        #: command arrives on time (see :meth:`bounds`).
        self.own_d = 0.5 * d
        self.delay = 1  # [ticks] the link's delay :attr:`rows` are for
        own = np.column_stack([self.own_d, np.zeros(n), lo + room, hi - room])
        # Every curve as rows (K, n, 4) with its tolerance: qpik's own, then the robot's.
        self.rows = np.ascontiguousarray(np.stack([own, *curves]))
        self.tolerance = np.array([0.0] + [LIMIT_TOLERANCE] * len(curves))
        self.lo, self.hi = np.zeros(n), np.zeros(n)  # [rad/s] this step's bounds
        self.rate = np.zeros((2, n))  # [rad/s^2] how fast they move (lower, upper)
        z = np.zeros(n)
        warm_up(
            curve_bounds,
            z,
            z,
            self.dt,
            self.rows,
            self.tolerance,
            self.v_max,
            self.a_cap,
            self.lo,
            self.hi,
            self.rate,
        )

    def bounds(self, q: np.ndarray, v: np.ndarray, delay: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """The velocity bounds [rad/s] for a command applied next period, the joints at
        ``q`` [rad] moving at ``v`` [rad/s] now (:func:`curve_bounds`; :attr:`rate` how
        fast they move), on a link whose commands the robot applies up to ``delay`` ticks
        after the state they answer (1: on time).

        A limiter that keeps every command within ``a_cap T`` of what the robot may have
        changes the robot's velocity by ``a_cap T / delay`` per tick when the robot applies
        each command ``delay`` ticks late. qpik's own curve then counts on ``1 / delay`` of
        its deceleration, so that the joints still stop inside the range (with two ticks
        late it would only just; with three they passed it)."""
        if delay != self.delay:
            self.delay = delay
            self.rows[0, :, 0] = self.own_d / max(delay, 1)
        curve_bounds(
            q,
            v,
            self.dt,
            self.rows,
            self.tolerance,
            self.v_max,
            self.a_cap,
            self.lo,
            self.hi,
            self.rate,
        )
        return self.lo, self.hi


@kernel
def curve_bounds(
    q: np.ndarray,
    v: np.ndarray,
    dt: float,
    rows: np.ndarray,
    tolerance: np.ndarray,
    v_cap: np.ndarray,
    a_cap: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    rate: np.ndarray,
) -> None:
    """Velocity bounds [rad/s] into ``lo``, ``hi`` for the joints at ``q`` [rad] moving at
    ``v`` [rad/s], read one period ahead (at ``q + v dt``): per joint the strictest of the
    curves ``rows[k, i] = (d, offset, q_lower, q_upper)``, each ``min(v_cap, max(0,
    -offset + sqrt(max(0, 2 d (q_upper - q))))) - tolerance[k]`` (never below 0) and its
    mirror, libfranka's ``getUpperJointVelocityLimits`` form; then ``a_cap dt`` closer to
    zero where it is not yet (the drift a constant-acceleration extrapolation of one lost
    command adds). ``rate`` (2, n) [rad/s^2]: how fast each bound moves, lower and upper,
    as the joint moves at ``v`` (``-d v / sqrt(2 d (q_upper - q))`` on the curve's slope,
    0 where it is flat), so that a limiter can follow it without lagging."""
    for i in range(q.shape[0]):
        x = q[i] + v[i] * dt
        h, h_rate = v_cap[i], 0.0
        low, low_rate = -v_cap[i], 0.0
        for k in range(rows.shape[0]):
            d, off, q_lo, q_up = rows[k, i, 0], rows[k, i, 1], rows[k, i, 2], rows[k, i, 3]
            root_up = math.sqrt(max(0.0, 2.0 * d * (q_up - x)))
            root_down = math.sqrt(max(0.0, 2.0 * d * (x - q_lo)))
            up = max(min(v_cap[i], max(0.0, -off + root_up)) - tolerance[k], 0.0)
            down = min(max(-v_cap[i], min(0.0, off - root_down)) + tolerance[k], 0.0)
            if up < h:
                h = up
                sloped = 0.0 < up < v_cap[i] - tolerance[k] and root_up > 0.0
                h_rate = -d * v[i] / root_up if sloped else 0.0
            if down > low:
                low = down
                sloped = -v_cap[i] + tolerance[k] < down < 0.0 and root_down > 0.0
                low_rate = -d * v[i] / root_down if sloped else 0.0
        drift = a_cap[i] * dt
        hi[i] = min(h, max(h - drift, 0.0))
        lo[i] = max(low, min(low + drift, 0.0))
        rate[0, i] = max(low_rate, 0.0)  # (a bound moving away is no constraint)
        rate[1, i] = min(h_rate, 0.0)


@kernel
def meet(lo: float, hi: float, w_lo: float, w_hi: float) -> tuple[float, float]:
    """The window ``[lo, hi]`` narrowed to where it meets ``[w_lo, w_hi]``; where the two
    do not meet, the end of ``[lo, hi]`` nearest the other (the earlier window wins)."""
    if w_hi < lo:
        return lo, lo
    if w_lo > hi:
        return hi, hi
    return max(lo, w_lo), min(hi, w_hi)


@kernel
def limit_received(
    u: np.ndarray,
    v_r: np.ndarray,
    pred: np.ndarray,
    n_pred: int,
    flight: np.ndarray,
    n_flight: int,
    v_lo: np.ndarray,
    v_hi: np.ndarray,
    rate: np.ndarray,
    a_max: np.ndarray,
    a_cap: np.ndarray,
    j_max: np.ndarray,
    dt: float,
    lost: int,
    out: np.ndarray,
) -> None:
    r"""The command [rad/s] nearest ``u`` that keeps the limits whatever the robot does
    with the commands in flight, into ``out``; ``lost``: the ticks the robot may
    extrapolate a value before the command comes (0: it holds; 1: a real FR3,
    :data:`LostCommand`).

    The robot applies the commands it receives in the order sent, any of them or none at
    a tick (franky-sim holds the last one). So the next command ``c`` may follow any
    value ``x`` of :math:`X = \{v_r\} \cup` ``flight[:n_flight]`` (``v_r``: the received
    ``dq_d``; the commands in flight, oldest first), reached from any value ``y`` before
    it: ``pred[:n_pred]`` for ``x = v_r`` (what ``dq_d`` may have been the tick before),
    ``v_r`` or an earlier command in flight for the others, or ``x`` itself (held). Per
    joint, three windows, each kept where it meets the ones before (:func:`meet`):

    1. acceleration: :math:`|c - x| \le a_{cap} T` for every ``x`` in ``X``;
    2. jerk: :math:`|c - 2x + y| \le j T^2` for every ``(y, x)`` (a hold, ``y = x``, is
       inside window 1, since :math:`a_{cap} \le j T`), and after ``x`` extrapolated
       ``e`` ticks (``e`` up to ``lost``: the robot at :math:`x + e (x - y)`, then ``c``):
       :math:`|c - x - (1 + e)(x - y)| \le j T^2`;
    3. libfranka's ``limitRate`` window from which the velocity can still stop at
       ``v_lo``/``v_hi``: :math:`(c - v_r)/T \le r_{hi} + (j / a_{max}) (v_{hi} - v_r)`
       within :math:`\pm a_{max}` (``rate``: how fast a braking curve's bound moves,
       from :func:`curve_bounds`), and the mirror.

    The robot checks the first two; the third is how the command approaches a bound, and
    ``limitRate`` too takes it after the jerk. It is taken from ``v_r`` alone, so while a
    command further out than ``v_r`` is in flight it can ask to turn back sooner than
    the jerk allows after that command: then the jerk wins (before, the robot saw 1.08
    of its jerk limit on a link one tick late, braking at the velocity limit).

    Holding the newest command in flight meets the first two windows the command before
    it met, so window 1 is never empty and window 2 is not while the link only holds;
    with nothing in flight and ``pred = v_r - a_r T`` this is libfranka's
    ``limitRate`` against ``dq_d`` and ``ddq_d``, its acceleration then within the cap."""
    for i in range(u.shape[0]):
        cap, jt = a_cap[i] * dt, j_max[i] * dt * dt  # [rad/s] per tick
        lo, hi = v_r[i] - cap, v_r[i] + cap
        for k in range(n_flight):
            lo, hi = max(lo, flight[k, i] - cap), min(hi, flight[k, i] + cap)
        if lo > hi:  # (not while the commands before kept it: the middle of their spread)
            lo = hi = 0.5 * (lo + hi)
        j_lo, j_hi = -math.inf, math.inf
        for k in range(n_pred):
            j_lo, j_hi = _jerk_window(v_r[i], pred[k, i], jt, lost, j_lo, j_hi)
        for k in range(n_flight):
            x = flight[k, i]
            j_lo, j_hi = _jerk_window(x, v_r[i], jt, lost, j_lo, j_hi)
            for m in range(k):
                j_lo, j_hi = _jerk_window(x, flight[m, i], jt, lost, j_lo, j_hi)
        lo, hi = meet(lo, hi, j_lo, j_hi)
        ratio = j_max[i] / a_max[i]
        s_hi = min(rate[1, i] + ratio * (v_hi[i] - v_r[i]), a_max[i])
        s_lo = max(rate[0, i] + ratio * (v_lo[i] - v_r[i]), -a_max[i])
        lo, hi = meet(lo, hi, v_r[i] + min(s_lo, s_hi) * dt, v_r[i] + s_hi * dt)
        out[i] = min(max(u[i], lo), hi)


@kernel
def _jerk_window(
    x: float, y: float, jt: float, lost: int, lo: float, hi: float
) -> tuple[float, float]:
    """The window ``[lo, hi]`` [rad/s] narrowed to the commands within ``jt`` (jerk x
    period^2) of the robot's next value after ``y`` then ``x``, and after ``x`` then ``e``
    ticks extrapolated at ``x - y`` for ``e`` up to ``lost`` (:func:`limit_received`)."""
    for e in range(lost + 1):
        mid = x + (1.0 + e) * (x - y)
        lo, hi = max(lo, mid - jt), min(hi, mid + jt)
    return lo, hi
