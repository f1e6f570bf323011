"""Runtime safety after the resolver, as MoveIt Servo applies it: singularity slow-down
and halt, velocity scaling, joint-limit margins. Each feature has its own switch; the
stepper applies the filter to every command and records its status per step.

Singularity (Servo's ``velocityScalingFactorForSingularity``, in qpik's terms): with
``J = U S V^T``, ``u`` the left singular vector of the smallest singular value is the
task direction toward (or away from) the nearest singularity. Its sign is fixed by a
look-ahead: the joints step by ``J^+ u / 100`` (capped at 0.01 rad); if cond(J) there is
lower, ``u`` pointed away and is flipped. Where that would halt an approach (cond past
the hard stop), the direction is checked once more along the command itself (a 0.001 rad
step of it: leaving if cond falls), since at a singularity ``u``'s sign is arbitrary. The law's task velocity ``v`` approaches the singularity when
``u . v > 0``. The command is scaled by ``1 - (c - lower) / (upper - lower)`` for
``lower < c < upper``, with ``upper = hard_stop`` approaching and
``lower + (hard_stop - lower) leaving_multiplier`` leaving. Approaching, it halts at
``c >= hard_stop`` (Servo's rule). Leaving is never halted: past ``hard_stop`` the
command keeps the ramp's value there, ``1 - 1 / leaving_multiplier`` (0.5 with Servo's
2), so an arm that starts at or beyond the hard stop can still get out. (Servo's code
halts a leaving motion past its leaving threshold, and between ``hard_stop`` and that
threshold lets it go at full speed.)

Velocity limits: a command over a joint's velocity limit is scaled as a whole (its
direction kept), ``scale = min_i v_max_i / |q_dot_i|``, or clipped per joint.

Joint-limit margins: a joint moving toward a limit within ``margin`` slows the whole
command by ``d / margin`` (``d``: its distance to the limit), and the step never carries
it past the limit; at the limit the command halts (motion away is free).

Collisions (Servo's collision check, for the closed-form resolvers; a QP resolver keeps
the pairs apart with hard rows instead, :mod:`qpik.stack.constraints.collision`): for each geom
pair within the detection distance ``d_det`` that the command brings closer
(``d_dot = j_d q_dot < 0``, :mod:`qpik.model.collision`), the whole command is scaled by
``(d - d_min) / (d_det - d_min)``, and never so that the step would carry the pair past
``d_min``; at ``d <= d_min`` an approach halts (motion that opens the pair is free).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from functools import cached_property
from typing import Any

import numpy as np

from qpik._jit import warm_up
from qpik.config.simulation import SafetyConfig
from qpik.errors import ConfigError
from qpik.laws import Problem
from qpik.model.robot import Robot
from qpik.record.base import StepRecord
from qpik.run._kernels import (
    collision_scale,
    finish_command,
    safety_common,
    singular_direction,
)

__all__ = [
    "SAFETY_NAMES",
    "SafetyFilter",
    "SafetyParams",
    "SafetyRecord",
    "SafetyStatus",
    "singularity_scale",
]


class SafetyStatus(IntEnum):
    """What the safety filter did to a step's command (``steps.csv``'s ``safety``)."""

    OK = 0  # unchanged
    DECELERATE_SINGULARITY = 1  # slowed, approaching a singularity
    LEAVING_SINGULARITY = 2  # slowed, leaving a singularity
    HALT_SINGULARITY = 3  # zero: too close to a singularity
    SCALED_VELOCITY = 4  # scaled into the velocity limits (direction kept)
    CLIPPED_VELOCITY = 5  # clipped per joint into the velocity limits
    DECELERATE_JOINT_LIMIT = 6  # slowed within a joint-limit margin
    HALT_JOINT_LIMIT = 7  # zero: a joint at its limit, moving further
    DECELERATE_COLLISION = 8  # slowed, a geom pair inside the detection distance closing
    HALT_COLLISION = 9  # zero: a geom pair at the minimum distance, closing


#: Statuses by value (a tuple index: cheaper than the enum's lookup in a step).
_STATUS: tuple[SafetyStatus, ...] = tuple(sorted(SafetyStatus, key=int))
#: Status names by value.
SAFETY_NAMES: dict[int, str] = {s.value: s.name.lower() for s in SafetyStatus}


#: Which safety features run, with Servo's parameter names and defaults: the ``safety:``
#: block's own class (one definition for the task file and the Python API; its fields
#: and their meaning: :class:`~qpik.config.SafetyConfig`).
SafetyParams = SafetyConfig


def singularity_scale(
    cond: float, approaching: bool, lower: float, hard_stop: float, multiplier: float
) -> tuple[float, SafetyStatus]:
    """Servo's slow-down factor at condition number ``cond`` (see the module docstring)."""
    if not cond > lower:  # also NaN: no information, no scaling
        return 1.0, SafetyStatus.OK
    if approaching:
        if cond >= hard_stop:
            return 0.0, SafetyStatus.HALT_SINGULARITY
        return 1.0 - (cond - lower) / (hard_stop - lower), SafetyStatus.DECELERATE_SINGULARITY
    upper = lower + (hard_stop - lower) * multiplier
    scale = max(1.0 - (cond - lower) / (upper - lower), 1.0 - 1.0 / multiplier)
    return scale, SafetyStatus.LEAVING_SINGULARITY


class SafetyFilter:
    """Applies :class:`SafetyParams` to each command, in place of the resolver's output.

    Args:
        robot: The robot (limits; its scratch data for the singularity look-ahead).
        params: The features and thresholds.
        dt: Control step [s] (the margin never lets a step cross a limit).
        rows: The task rows of a masked law (its look-ahead Jacobians keep the same).
        collision: The geom pairs (:class:`~qpik.model.collision.DistanceRows`) for
            ``params.collision``; None: no collision check.
    """

    def __init__(
        self,
        robot: Robot,
        params: SafetyParams,
        dt: float,
        rows: np.ndarray | None = None,
        collision=None,
    ) -> None:
        self.rows = rows  # the task rows of a masked law (None: all six)
        self.collision = collision if params.collision else None
        if params.velocity not in ("off", "scale", "clip"):
            raise ConfigError(f"safety.velocity: 'off', 'scale' or 'clip', got {params.velocity!r}")
        self.robot, self.params, self.dt = robot, params, float(dt)
        self._qd = np.zeros(robot.n)
        self._u = np.zeros(6)
        self._V = np.eye(6)  # the last step's left singular vectors (the warm start)
        self._warm = False  # was the last step's cond(J) under the lower threshold?
        self._no_J = np.zeros((0, robot.n))  # the check off: an empty J for the kernel
        self._margin = -1.0 if params.joint_limit_margin is None else params.joint_limit_margin
        half = (robot.q_max - robot.q_min) / 2  # [rad] (inf for an unlimited joint)
        if self._margin > 0 and np.any(self._margin >= half):
            j = int(np.argmin(half))
            raise ConfigError(
                f"safety.joint_limit_margin: {self._margin:g} rad is at least half the range of "
                f"joint {robot.joint_names[j]} [{robot.q_min[j]:.4g}, {robot.q_max[j]:.4g}] rad "
                f"(at most {half[j]:.4g})"
            )
        self._velocity = {"off": 0, "scale": 1, "clip": 2}[params.velocity]
        self.status = SafetyStatus.OK
        self.scale = 1.0
        self.cond = float("nan")
        # Compile (or load) the kernels now, not in the first control step.
        n = robot.n
        warm_up(singular_direction, np.eye(6, n), self._u, np.eye(6), False)
        warm_up(
            safety_common,
            np.eye(6, n),
            self._u,
            np.eye(6),
            False,
            True,
            17.0,
            np.zeros(n),
            np.zeros(n),
            self._qd,
            robot.q_min,
            robot.q_max,
            0.1,
            0.01,
            robot.v_max,
            1,
        )
        warm_up(
            finish_command,
            np.zeros(n),
            np.zeros(n),
            1.0,
            0,
            np.zeros(n),
            robot.q_min,
            robot.q_max,
            0.1,
            0.01,
            1.0,
            0,
            robot.v_max,
            1,
        )
        if self.collision is not None:
            c = self.collision
            warm_up(collision_scale, c.jac, c.distance, 0, np.zeros(n), 0.01, 0.1, self.dt)

    def filter(self, q: np.ndarray, qd: np.ndarray, problem: Problem | None) -> np.ndarray:
        """The safe command for ``qd`` at ``q`` (a buffer); sets :attr:`status`,
        :attr:`scale` and :attr:`cond`. ``problem`` (the law's J and v) is needed for the
        singularity check; without one it is skipped.

        Away from singularities and without collision pairs the whole filter is one
        compiled call (:func:`~qpik.run._kernels.safety_common`); otherwise Servo's
        look-ahead and the collision check run here and
        :func:`~qpik.run._kernels.finish_command` combines their scales the same way."""
        p = self.params
        lower = p.lower_singularity_threshold
        singularity = p.singularity and problem is not None
        if singularity and problem is not None:
            J = np.ascontiguousarray(problem.J)
            if len(self._u) != J.shape[0]:  # a masked task: its own row count
                self._u, self._V = np.zeros(J.shape[0]), np.eye(J.shape[0])
                self._warm = False
        else:
            J = self._no_J
        # The eigenvectors are warm-started from the last step's only where that step was
        # well away from a singularity: there the result agrees with a cold start to
        # rounding. Near one, u's sign (and at a repeated sigma_min, u itself) is
        # arbitrary and the look-ahead decides from it, so a cold start keeps it the same.
        robot = self.robot
        if self.collision is None:
            done, scale, code, cond, lam_min = safety_common(
                J,
                self._u,
                self._V,
                self._warm,
                singularity,
                lower,
                q,
                qd,
                self._qd,
                robot.q_min,
                robot.q_max,
                self._margin,
                self.dt,
                robot.v_max,
                self._velocity,
            )
        else:
            done, scale, code = False, 1.0, 0
            cond, lam_min = math.nan, 0.0
            if singularity:
                cond, lam_min = singular_direction(J, self._u, self._V, self._warm)
        self.cond = cond
        self._warm = singularity and cond < lower  # not inf, NaN
        if not done:  # the look-ahead, the collision check; then the same combination
            status = 0
            if singularity and problem is not None and cond > lower:
                scale, s = self._singularity(q, problem, qd, cond, lam_min)
                status = int(s)
            c_scale, c_code = 1.0, 0
            if self.collision is not None:
                c_scale, c_code = self._collision(q, qd, problem)
            scale, code = finish_command(
                qd,
                self._qd,
                scale,
                status,
                q,
                robot.q_min,
                robot.q_max,
                self._margin,
                self.dt,
                c_scale,
                c_code,
                robot.v_max,
                self._velocity,
            )
        self.scale, self.status = scale, _STATUS[code]
        return self._qd

    def _collision(
        self, q: np.ndarray, qd: np.ndarray, problem: Problem | None
    ) -> tuple[float, int]:
        """The collision slow-down's (scale, status) at ``q`` (the robot is there after a
        law ran; it is moved there otherwise)."""
        c = self.collision
        assert c is not None, "only with collision rows"
        if problem is None:
            self.robot.update(q)
        count = c.update(self.dt)
        if not count:
            return 1.0, 0
        return collision_scale(c.jac, c.distance, count, qd, c.d_min, c.d_det, self.dt)

    def _cond_at(self, q: np.ndarray, rows: np.ndarray | None) -> float:
        J = self.robot.jacobian_at(q)
        if rows is not None:  # a masked task: its rows
            J = J[rows]
        m = J.shape[0]
        return singular_direction(np.ascontiguousarray(J), np.zeros(m), np.eye(m), False)[0]

    def _singularity(
        self, q: np.ndarray, problem: Problem, qd: np.ndarray, cond: float, lam_min: float
    ) -> tuple[float, SafetyStatus]:
        """Servo's scale past the lower threshold: ``cond``, ``lam_min`` and :attr:`_u`
        are this step's check of ``problem.J``; the look-ahead fixes ``u``'s sign."""
        p = self.params
        J, v = problem.J, problem.v
        u = self._u
        rows = self.rows
        if np.isfinite(cond):  # the look-ahead fixes u's sign
            # Servo steps by J^+ u / 100 = J^T u / (100 sigma_min^2); that step is capped
            # here at 0.01 rad, since near a singularity it grows without bound.
            step = (J.T @ u) / (100.0 * lam_min)
            norm = float(np.linalg.norm(step))
            if norm > 1e-2:
                step *= 1e-2 / norm
            if cond >= self._cond_at(q + step, rows):
                u = -u
        approaching = float(u @ v) > 0.0
        if approaching and cond >= p.hard_stop_singularity_threshold:
            # About to halt: at (or next to) a singularity u's sign says little, so look
            # along the command itself (0.001 rad of it): it leaves if cond(J) falls.
            norm = float(np.linalg.norm(qd))
            if norm > 0.0:
                approaching = self._cond_at(q + qd * (1e-3 / norm), rows) >= cond
        return singularity_scale(
            cond,
            approaching,
            p.lower_singularity_threshold,
            p.hard_stop_singularity_threshold,
            p.leaving_singularity_threshold_multiplier,
        )


@dataclass
class SafetyRecord(StepRecord):
    """The safety filter's outcome per step: status, the scale it applied, cond(J) (NaN
    where the singularity check did not run). In steps.csv: ``safety`` (by name),
    ``safety_scale``; on the Rerun timeline: ``safety/status``, ``safety/scale``."""

    key = "safety"
    place = 20
    ring_columns = {"safety": 1, "safety_scale": 1, "safety_cond": 1}  # noqa: RUF012
    status: np.ndarray
    scale: np.ndarray
    cond: np.ndarray

    @classmethod
    def empty(cls, steps: int) -> SafetyRecord:
        return cls(np.zeros(steps, dtype=np.int64), np.ones(steps), np.full(steps, np.nan))

    def record(self, k: int, safety: SafetyFilter) -> None:
        self.status[k] = int(safety.status)
        self.scale[k] = safety.scale
        self.cond[k] = safety.cond

    @cached_property
    def names(self) -> np.ndarray:
        """The status of each step by name."""
        return np.array([SAFETY_NAMES[int(s)] for s in self.status])

    @classmethod
    def from_rows(cls, col: Any, context: Any) -> SafetyRecord | None:
        status = col("safety")  # -1: no safety filter
        if not (status >= 0).any():
            return None
        return cls(
            np.maximum(status, 0).astype(np.int64),
            col("safety_scale").copy(),
            col("safety_cond").copy(),
        )

    def csv_columns(self, results: Any) -> list[tuple[str, np.ndarray]]:
        return [("safety", self.names), ("safety_scale", self.scale)]

    def rerun_series(self, results: Any) -> dict[str, np.ndarray]:
        return {"safety/status": self.status.astype(float), "safety/scale": self.scale}

    def summary(self) -> dict:
        """Steps per status, and the smallest scale applied."""
        return {
            "status_counts": {
                name: int(np.count_nonzero(self.status == code))
                for code, name in SAFETY_NAMES.items()
            },
            "min_scale": float(self.scale.min()) if len(self.scale) else 1.0,
        }
