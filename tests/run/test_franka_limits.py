"""A Franka's limits held on what the robot receives (qpik.run.franka_limits, .franka_received,
the plant's limit): against libfranka's published limitRate written here, and on a robot
simulated tick by tick that receives some commands late, holding the last one (as
franky-sim does) or extrapolating it at constant acceleration (as libfranka documents a
real FR3 does), its own record of what it applied checked against the limits and against
the plant's count of late and dropped commands."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from robotkit import make_robot

from qpik.run.franka import FrankaPlant
from qpik.run.franka_limits import LIMIT_TOLERANCE, limit_received

DT = 1e-3  # [s]


def limit_rate(v_hi, v_lo, a_max, j_max, u, v_last, a_last):
    """libfranka's ``limitRate`` for joint velocities (src/rate_limiting.cpp), per joint,
    written from its published source for this test."""
    out = np.empty_like(u)
    for i in range(len(u)):
        jerk = ((u[i] - v_last[i]) / DT - a_last[i]) / DT
        acc = a_last[i] + max(min(jerk, j_max[i]), -j_max[i]) * DT
        safe_hi = min((j_max[i] / a_max[i]) * (v_hi[i] - v_last[i]), a_max[i])
        safe_lo = max((j_max[i] / a_max[i]) * (v_lo[i] - v_last[i]), -a_max[i])
        out[i] = v_last[i] + max(min(acc, safe_hi), safe_lo) * DT
    return out


def robot_curve(q, rows):
    """libfranka's getUpper/LowerJointVelocityLimits at ``q`` for curve ``rows`` (n, 4)."""
    d, off, lo, hi = rows.T
    up = np.minimum(2.62e9, np.maximum(0, -off + np.sqrt(np.maximum(0, 2 * d * (hi - q)))))
    down = np.maximum(-2.62e9, np.minimum(0, off - np.sqrt(np.maximum(0, 2 * d * (q - lo)))))
    return down + LIMIT_TOLERANCE, up - LIMIT_TOLERANCE


def test_the_limiter_is_libfrankas_limit_rate_against_the_received_command(rng):
    """For random received velocities and accelerations inside the cap, random wanted
    commands and random velocity bounds, the command is libfranka's limitRate of the
    received ``dq_d`` and acceleration, its acceleration then within qpik's cap, to
    rounding (a robot that holds a lost command: one that extrapolates it keeps a
    window more, below)."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", lost_command="hold")
    lim = plant.limits
    out = np.zeros(7)
    for _ in range(2000):
        v_r = rng.uniform(-1, 1, 7) * lim.v_max
        a_r = rng.uniform(-1, 1, 7) * lim.a_cap
        u = v_r + rng.normal(0, 1, 7) * rng.choice([1e-4, 1e-2, 1.0])
        hi = np.maximum(rng.uniform(0.3, 1.0, 7) * lim.v_max, v_r)
        lo = np.minimum(-rng.uniform(0.3, 1.0, 7) * lim.v_max, v_r)
        limit_received(
            u,
            v_r,
            (v_r - a_r * DT)[None],  # the state before: dq_d one tick earlier
            1,
            np.zeros((1, 7)),
            0,  # nothing in flight
            lo,
            hi,
            np.zeros((2, 7)),
            lim.a_max,
            lim.a_cap,
            lim.j_max,
            DT,
            0,  # the robot holds a lost command: libfranka's limitRate
            out,
        )
        ref = limit_rate(hi, lo, lim.a_max, lim.j_max, u, v_r, a_r)
        ref = v_r + np.clip((ref - v_r) / DT, -lim.a_cap, lim.a_cap) * DT
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)


class SimulatedFranka:
    """A robot that applies, at each 1 ms tick, the newest command that has arrived, and
    otherwise holds the last one (``hold``) or extrapolates it at its last acceleration
    (``extrapolate``); each command arrives ``delay`` ticks after the state it answers
    (1: on time), never before one sent earlier. Its own log: the velocity applied at
    every tick."""

    def __init__(self, q0: np.ndarray, mode: str) -> None:
        self.q, self.v, self.a = q0.copy(), np.zeros(7), np.zeros(7)
        self.mode, self.tick = mode, 0
        self.inbox: list[tuple[int, int, np.ndarray]] = []  # (arrives at, sent at, cmd)
        self.applied = [np.zeros(7)]
        self.sent: list[tuple[int, np.ndarray]] = []  # (tick sent at, cmd)
        self.dropped = 0  # commands that arrived in a tick with a later one: never applied

    @property
    def late(self) -> int:
        """What a recorder of states and commands counts: commands the next tick's applied
        velocity does not show (a command equal to what the robot had is not one)."""
        ap = self.applied
        return sum(
            1
            for t, c in self.sent
            if t + 1 < len(ap)
            and np.max(np.abs(c - ap[t])) > 1e-5
            and np.max(np.abs(c - ap[t + 1])) > 1e-5
        )

    def state(self):
        return SimpleNamespace(
            q=self.q.copy(),
            dq=self.v.copy(),
            dq_d=self.v.astype(np.float32).astype(float),
            O_T_EE=np.eye(4).ravel(),
            time=SimpleNamespace(to_sec=lambda t=self.tick * DT: t),
            control_command_success_rate=1.0,
        )

    def send(self, cmd: np.ndarray, delay: int) -> None:
        # One socket, one machine: packets arrive in the order they were sent.
        arrives = max(self.tick + delay, self.inbox[-1][0] if self.inbox else 0)
        self.inbox.append((arrives, self.tick, cmd.copy()))
        self.sent.append((self.tick, cmd.copy()))

    def step(self) -> None:
        self.tick += 1
        arrived = [m for m in self.inbox if m[0] <= self.tick]
        self.inbox = [m for m in self.inbox if m[0] > self.tick]
        if arrived:  # the last to arrive wins (franky-sim takes every packet as it comes)
            last = max(arrived, key=lambda m: (m[0], m[1]))
            self.dropped += len(arrived) - 1
            v = last[2].astype(np.float32).astype(float)
        elif self.mode == "extrapolate":
            v = self.v + self.a * DT
        else:
            v = self.v.copy()
        self.a = (v - self.v) / DT
        self.q += v * DT
        self.v = v
        self.applied.append(v)


def _drive(plant, sim, want, ticks, rng, late_share):
    """The plant answering every state of ``sim`` with the limit of ``want(k, q)``; a
    command is late by one or two ticks with the given share."""
    for k in range(ticks):
        plant._take(sim.state())
        plant.states += 1
        cmd = plant.limit(want(k, sim.q), sim.q).copy()
        plant.received.sent(cmd)
        roll = rng.random()
        sim.send(cmd, 1 if roll >= late_share else (2 if roll >= late_share / 4 else 3))
        sim.step()
    plant._take(sim.state())


def _received_peaks(robot, applied):
    v = np.array(applied)
    a = np.diff(v, axis=0) / DT
    j = np.diff(a, axis=0) / DT
    return (
        float(np.max(np.abs(v) / robot.v_max)),
        float(np.max(np.abs(a) / robot.a_max)),
        float(np.max(np.abs(j) / robot.j_max)),
    )


@pytest.mark.parametrize(
    ("mode", "lost", "jerk"),
    [
        ("hold", "hold", 1.0),
        ("hold", "extrapolate", 1.0),
        ("extrapolate", "extrapolate", 1.0),
        ("extrapolate", "hold", 2.0),
    ],
)
def test_late_commands_never_make_the_robot_jump(mode, lost, jerk, rng):
    """Wanted: 3x the velocity limits, reversed every 50 ms; 10 % of the commands arrive
    one or two ticks late. What the robot applied (its own record) keeps the velocity,
    acceleration and jerk limits, on a robot that holds a late command (franky-sim) and
    on one that extrapolates it at constant acceleration (a real FR3: ``lost_command``'s
    default with ``realtime`` enforce). Set to ``hold``, on a robot that extrapolates, it sees up to twice
    the jerk limit (libfranka's limitRate's exposure, which the check would catch). The
    plant's received peaks are the robot's, its late count a recorder's of the robot's
    ticks."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", lost_command=lost)
    q0 = (robot.q_min + robot.q_max) / 2
    sim = SimulatedFranka(q0, mode)

    def want(k, q):
        return (1.0 if (k // 50) % 2 == 0 else -1.0) * 3.0 * robot.v_max

    _drive(plant, sim, want, 3000, rng, 0.10)
    v, a, j = _received_peaks(robot, sim.applied)
    assert v <= 1.0 and a <= 1.0 and j <= jerk, (v, a, j)
    cap = float(np.max(plant.limits.a_cap / robot.a_max))  # [of the limit] 0.49 or 0.245
    assert a > 0.8 * cap and j > 0.4  # it was pushed hard: the check could fail
    if jerk > 1.0:
        assert j > 1.0  # ... and it does, with the extrapolation not kept
    got = plant.received.report()
    for name, value in (("velocity", v), ("acceleration", a), ("jerk", j)):
        assert abs(got["received_peak"][name] - value) < 1e-6, (name, got, value)
    assert got["late"] > 10 and got["late"] == sim.late


@pytest.mark.parametrize("seed", range(3))
def test_many_commands_in_flight_and_unanswered_states_keep_every_limit(seed):
    """A link far worse than the test above (a loaded machine): 30 % of the commands
    arrive 2 to 8 ticks late, so up to eight are in flight at once, and the loop leaves
    5 % of the states unanswered. A robot that holds (franky-sim) may apply any command in
    flight, in order, skipping the others; what it applied (its own record) still keeps
    the velocity, acceleration and jerk limits, and the plant's peaks are the robot's.
    (The limiter before, which kept only the newest command in flight and dropped its
    window where it did not meet the received one, let the robot see 3 to 4 times the
    jerk limit here.)"""
    rng = np.random.default_rng(seed)
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", lost_command="hold")
    sim = SimulatedFranka((robot.q_min + robot.q_max) / 2, "hold")
    most = 0
    for k in range(3000):
        if rng.random() < 0.05:  # the loop is late: this state goes unanswered
            sim.step()
            continue
        plant._take(sim.state())
        u = (1.0 if (k // 50) % 2 == 0 else -1.0) * 3.0 * robot.v_max
        cmd = plant.limit(u, sim.q).copy()
        plant.received.sent(cmd)
        most = max(most, plant.received.n_flight)
        sim.send(cmd, 1 if rng.random() >= 0.3 else int(rng.integers(2, 9)))
        sim.step()
    plant._take(sim.state())
    v, a, j = _received_peaks(robot, sim.applied)
    assert v <= 1.0 and a <= 1.0 and j <= 1.0, (v, a, j)
    assert a > 0.4 and j > 0.5 and most >= 4  # pushed hard, many in flight: it could fail
    assert sim.dropped > 0 and plant.received.dropped > 0
    got = plant.received.report()["received_peak"]
    assert abs(got["acceleration"] - a) < 1e-6 and got["jerk"] <= j + 1e-6


def test_a_command_overtaken_in_flight_is_dropped_and_one_shown_late_is_late():
    """The plant's account of two states: a command sent, the robot still showing the old
    one at the next state (late), then showing the command after it (the first never
    applied: dropped); the success rate counts both as not on time."""
    from qpik.run.franka_received import ReceivedLog

    v = np.ones(7)
    log = ReceivedLog(v, 10 * v, 5000 * v, DT)
    log.state(0.000, np.zeros(7), 1.0)
    log.sent(np.full(7, 0.001))  # c1, in answer to tick 0
    log.state(0.001, np.zeros(7), 1.0)  # held: c1 late
    assert log.in_flight and log.late == 1
    log.sent(np.full(7, 0.002))  # c2
    log.state(0.002, np.full(7, 0.002), 1.0)  # c2 shown, c1 never: dropped
    assert (log.on_time, log.late, log.dropped) == (1, 1, 1) and not log.in_flight
    assert log.rate == 0.5


def test_a_robot_that_sees_steps_is_what_the_check_would_catch(rng):
    """The same late robot answered by commands limited against the last command *sent*
    (the limiter qpik had before): the robot sees acceleration and jerk over the limits,
    so the check of the test above can fail."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore")
    sim = SimulatedFranka((robot.q_min + robot.q_max) / 2, "hold")
    last = np.zeros(7)
    for k in range(3000):
        plant._take(sim.state())
        u = (1.0 if (k // 50) % 2 == 0 else -1.0) * 3.0 * robot.v_max
        cmd = limit_rate(
            plant.limits.v_max,
            -plant.limits.v_max,
            robot.a_max * 0.98,
            plant.limits.j_max,
            u,
            last,
            (last - getattr(sim, "_last", last)) / DT,
        )
        sim._last, last = last, cmd
        sim.send(cmd, 2 if rng.random() < 0.1 else 1)
        sim.step()
    _, a, j = _received_peaks(robot, sim.applied)
    assert a > 1.0 or j > 1.0


@pytest.mark.parametrize("image", ["current", "legacy", "strictest"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_no_joint_passes_its_range_or_the_robots_curve(image, sign, rng):
    """Every joint driven at 3x its velocity limit toward an end, 5 % of the commands
    late: on the robot's own q, no joint passes the controller's range (the model's,
    narrowed to the curves' zero-speed points), every velocity it applied keeps each
    curve the system image has (libfranka's formula, here) and the acceleration and jerk
    limits hold while it brakes along them; and it did get there."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", system_image=image)
    sim = SimulatedFranka((robot.q_min + robot.q_max) / 2, "hold")
    curves = {
        "current": [robot.braking],
        "legacy": [robot.braking_legacy],
        "strictest": [robot.braking, robot.braking_legacy],
    }[image]
    qs = []

    def want(k, q):
        qs.append(q.copy())
        return sign * 3.0 * robot.v_max

    _drive(plant, sim, want, 4000, rng, 0.05)
    qs = np.array(qs)
    lim = plant.limits
    assert np.all(lim.q_hi <= robot.q_max) and np.all(lim.q_lo >= robot.q_min)
    end = lim.q_hi if sign > 0 else lim.q_lo
    assert np.all(sign * (qs - end) <= 1e-9), np.max(sign * (qs - end))
    applied = np.array(sim.applied[1:])
    for rows in curves:
        for q, v in zip(qs, applied, strict=True):
            lo, hi = robot_curve(q, rows)
            assert np.all(v <= hi + 1e-9) and np.all(v >= lo - 1e-9)
    assert np.all(sign * (qs[-1] - end) > -0.05)  # it went there, and stopped
    assert plant.overshoot <= 0.0
    _, a, j = _received_peaks(robot, sim.applied)  # braking along the curves: no jump
    assert a <= 1.0 and j <= 1.0, (a, j)


def _on_time(plant, asks):
    """The commands for each row of ``asks`` to a robot that applies every one on time."""
    sim = SimulatedFranka((plant.robot.q_min + plant.robot.q_max) / 2, "hold")
    out = []
    for u in asks:
        plant._take(sim.state())
        cmd = plant.limit(u, sim.q).copy()
        plant.received.sent(cmd)
        sim.send(cmd, 1)
        sim.step()
        out.append(cmd)
    return np.array(out)


@pytest.mark.parametrize("seed", range(3))
def test_random_asks_stay_inside_every_limit(seed):
    """Random steps, spikes and reversals up to 3x the velocity limit, every command on
    time: each sent command, its acceleration and jerk stay inside the limits (the
    acceleration inside qpik's cap, jerk x period)."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore")
    rng = np.random.default_rng(seed)
    asks = np.repeat(rng.uniform(-3, 3, (40, 7)) * robot.v_max, 50, axis=0)
    asks[rng.integers(0, len(asks), 40)] *= -1  # one-step reversals
    sent = _on_time(plant, asks)
    v = np.vstack([np.zeros(7), sent])
    a = np.diff(v, axis=0) / DT
    j = np.diff(np.vstack([np.zeros(7), a]), axis=0) / DT
    assert np.all(np.abs(v) <= robot.v_max)
    assert np.all(np.abs(a) <= plant.limits.a_cap + 1e-3)  # (float32 on the wire: 2e-7 rad/s)
    assert np.all(np.abs(j) <= robot.j_max)
    assert plant.received.late == 0 and plant.received.report()["received_peak"]["jerk"] <= 1.0


def test_a_smooth_command_passes_unchanged_and_a_stop_comes_to_rest():
    """A slow sine started at rest is sent exactly as asked; asked for zero after it has
    been pushed to a quarter of its velocity limits, the command brakes within the limits
    to exactly rest."""
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore")
    t = np.arange(2000) * DT
    asks = np.outer(0.3 * np.sin(np.pi * t / 2.0) ** 2, np.ones(7))
    np.testing.assert_allclose(_on_time(plant, asks), asks, rtol=0, atol=1e-12)
    ask = np.vstack([np.tile(0.25 * robot.v_max, (800, 1)), np.zeros((800, 7))])
    sent = _on_time(plant, ask)
    assert np.all(np.abs(sent[799]) > 0.22 * robot.v_max)
    assert np.all(sent[-1] == 0.0)


@pytest.mark.parametrize("realtime", ["enforce", "ignore"])
def test_a_stall_brakes_before_the_robots_stop_on_a_real_arm(realtime, rng):
    """The loop stalls for 12 ticks (the robot stops at 20): on a real arm (realtime
    enforce) the plant says why to brake; on a simulator it only counts the run; the
    latched warning comes once the success rate falls under 95 %."""
    from qpik.run.franka import BRAKE_RUN

    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, realtime)
    sim = SimulatedFranka((robot.q_min + robot.q_max) / 2, "hold")
    _drive(plant, sim, lambda k, q: 0.2 * robot.v_max * np.sin(k * DT), 200, rng, 0.0)
    assert plant.late_alarm is None and "warning" not in plant.link_status()
    for _ in range(12):  # ticks the loop does not answer
        sim.step()
    plant._take(sim.state())
    assert plant.received.late_run >= BRAKE_RUN
    if realtime == "enforce":
        assert "ticks in a row without a command on time" in plant.late_alarm
    else:
        assert plant.late_alarm is None
    assert plant.link_status()["longest_late_run"] >= 11
    assert "late commands" in plant.link_status()["warning"]


def _late_link(seed: int, late_share: float, most: int, image: str = "strictest"):
    """A robot from a random pose driven by random asks up to 3x its velocity limits,
    every joint toward one end or the other (a new choice every 0.7 s), on a link where
    ``late_share`` of the commands arrive 1 to ``most - 1`` ticks late, to a robot that
    holds a late command (franky-sim) and a plant set so (the full cap). Returns the plant,
    the robot simulated and the joints' positions at every state."""
    rng = np.random.default_rng(seed)
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", system_image=image, lost_command="hold")
    sim = SimulatedFranka(
        robot.q_min + rng.uniform(0.05, 0.95, 7) * (robot.q_max - robot.q_min), "hold"
    )
    qs = []
    for k in range(4000):
        if k % 700 == 0:
            sign = rng.choice([-1.0, 1.0], 7)
        qs.append(sim.q.copy())
        plant._take(sim.state())
        cmd = plant.limit(sign * rng.uniform(0.5, 3.0) * robot.v_max, sim.q).copy()
        plant.received.sent(cmd)
        sim.send(cmd, 1 if rng.random() >= late_share else int(rng.integers(2, most + 1)))
        sim.step()
    return plant, sim, np.array(qs)


@pytest.mark.parametrize("seed", range(2))
def test_a_robot_a_tick_behind_at_its_velocity_limit_sees_no_jerk_over_the_limit(seed):
    """Every command one tick late (the robot shows each a tick after it should: a loaded
    machine, as CI's), the joints driven to their velocity limits and braking along
    their curves: what the robot applied keeps the jerk limit. The window that lets a
    velocity stop at its bound (libfranka's limitRate) comes after the jerk window, as in
    limitRate itself: taken before it, against what the robot shows while a command
    faster than that is still in flight, it made the robot see 1.09 of the jerk limit
    here (CI's franky-sim saw 1.08)."""
    plant, sim, _ = _late_link(seed, 1.0, 2)
    v, a, j = _received_peaks(plant.robot, sim.applied)
    assert v > 0.9 and a > 0.4  # pushed to the limits: the check could fail
    assert v <= 1.0 and a <= 1.0 and j <= 1.0, (v, a, j)
    assert plant.received.late > 1000


@pytest.mark.parametrize("seed", range(2))
def test_a_link_three_ticks_behind_still_stops_every_joint_inside_its_range(seed):
    """90 % of the commands one or two ticks late: each command may move only a_cap T from
    every command the robot may still apply, so the robot's velocity changes by a third
    of that per tick. qpik's own braking curve counts on the link's measured delay (3
    ticks here), so every joint stops inside the controller's range and every velocity
    the robot applied keeps the robot's curves (with the delay not counted: joints 0.2 rad
    past the range)."""
    plant, sim, qs = _late_link(seed, 0.9, 3)
    robot, lim = plant.robot, plant.limits
    assert plant.received.delay == 3 and lim.delay == 3
    assert np.max(np.maximum(qs - lim.q_hi, lim.q_lo - qs)) <= 0.0
    near = np.min(np.minimum(lim.q_hi - qs, qs - lim.q_lo))
    assert near < 0.05  # it went near an end: the check could fail
    for rows in (robot.braking, robot.braking_legacy):
        for q, v in zip(qs, sim.applied[1:], strict=True):
            lo, hi = robot_curve(q, rows)
            assert np.all(v <= hi + 1e-9) and np.all(v >= lo - 1e-9)
    _, a, j = _received_peaks(robot, sim.applied)
    assert a <= 1.0 and j <= 1.0, (a, j)


def test_a_robot_that_extrapolates_keeps_the_jerk_limit_after_a_command_it_already_had():
    """30 % of the commands one tick late to a robot that extrapolates a lost one (a real
    FR3, ``lost_command``'s default on a real arm), reversals every 50 ms: a command equal to what
    the robot has is in flight too (the robot extrapolates while it is late, then applies
    it), so the command after it keeps the jerk limit (left out of flight, as for a robot
    that holds, the robot saw 1.47 of the jerk limit here)."""
    rng = np.random.default_rng(0)
    robot = make_robot("fr3")
    plant = FrankaPlant(robot, "127.0.0.1", DT, "ignore", lost_command="extrapolate")
    sim = SimulatedFranka((robot.q_min + robot.q_max) / 2, "extrapolate")
    for k in range(4000):
        plant._take(sim.state())
        u = (1.0 if (k // 50) % 2 == 0 else -1.0) * 3.0 * robot.v_max
        cmd = plant.limit(u, sim.q).copy()
        plant.received.sent(cmd)
        sim.send(cmd, 1 if rng.random() >= 0.3 else 2)
        sim.step()
    v, a, j = _received_peaks(robot, sim.applied)
    assert a <= 1.0 and j <= 1.0, (v, a, j)
    assert j > 0.9 and sim.late > 100  # pushed to the jerk limit, and late: it could fail


def test_the_robot_a_setting_names_decides_the_cap():
    """``lost_command``'s default follows ``realtime``: a real arm (enforce) extrapolates
    a lost command, and the cap is half the jerk limit x period (2.45 rad/s^2 on an FR3,
    with the margin); a simulator (ignore, franky-sim) holds it, the whole of it (4.9);
    a setting given wins. The service times its joint goals by the same cap."""
    from qpik.run.franka_limits import acceleration_cap

    robot = make_robot("fr3")
    for realtime, lost, cap in (
        ("enforce", None, 2.45),
        ("ignore", None, 4.9),
        ("ignore", "extrapolate", 2.45),
        ("enforce", "hold", 4.9),
    ):
        plant = FrankaPlant(robot, "127.0.0.1", DT, realtime, lost_command=lost)
        np.testing.assert_allclose(plant.limits.a_cap, cap, rtol=1e-12)
        assert plant.received.extrapolate == (cap < 3.0)
        kind = plant.limits.lost_command
        np.testing.assert_allclose(
            acceleration_cap(robot.a_max, robot.j_max, DT, kind) * 0.98, cap, rtol=1e-12
        )
