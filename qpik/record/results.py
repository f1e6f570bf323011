"""The results of a run, one row per control step, and their summary figures."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from qpik.model.robot import Robot, condition_number, manipulability
from qpik.model.rotations import quat_angle
from qpik.record.base import StepRecord
from qpik.reference import Reference

if TYPE_CHECKING:
    from qpik.record.collision import CollisionRecord
    from qpik.run.physics import PhysicsRecord
    from qpik.run.safety import SafetyRecord
    from qpik.stack.record import StackRecord

__all__ = ["Results"]


@dataclass
class Results:
    """Everything a run recorded, one row per control step (world frame, SI).

    ``q[k]`` is the joint state at step k and ``qd[k]`` the command computed there;
    ``position``/``quat`` the end-effector pose at ``q[k]``; ``law_error`` the law's own
    error ``[e_p; e_o]`` (e_o in the law's representation); ``jacobian`` the geometric
    Jacobian at ``q[k]``; ``step_us`` the controller's wall time [us].
    """

    robot: Robot
    reference: Reference
    q: np.ndarray
    qd: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    law_error: np.ndarray
    jacobian: np.ndarray
    step_us: np.ndarray
    q_final: np.ndarray
    meta: dict = field(default_factory=dict)
    #: The run's other per-step records by key, in steps.csv order (see
    #: :class:`~qpik.record.base.StepRecord`): the sinks go over these.
    records: dict[str, StepRecord] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.records = dict(sorted(self.records.items(), key=lambda item: item[1].place))

    @property
    def qp(self) -> StackRecord | None:
        """The resolver's per-step diagnostics against its closed form (a QP run)."""
        return self.records.get("qp")  # type: ignore[return-value]

    @property
    def physics(self) -> PhysicsRecord | None:
        """What the physics plant measured besides the joints (physics runs)."""
        return self.records.get("physics")  # type: ignore[return-value]

    @property
    def safety(self) -> SafetyRecord | None:
        """The safety filter's per-step record (runs with a safety block)."""
        return self.records.get("safety")  # type: ignore[return-value]

    @property
    def collision(self) -> CollisionRecord | None:
        """The closest geom pair per step (runs with a collision block)."""
        return self.records.get("collision")  # type: ignore[return-value]

    @property
    def t(self) -> np.ndarray:
        """Loop time of each step [s]."""
        return self.reference.t

    @cached_property
    def e_pos(self) -> np.ndarray:
        """|p_ref - p| [m] per step."""
        return np.linalg.norm(self.reference.position - self.position, axis=1)

    @cached_property
    def e_ori(self) -> np.ndarray:
        """Rotation angle between reference and actual orientation [rad] per step."""
        return quat_angle(self.reference.quat, self.quat)

    @cached_property
    def manipulability(self) -> np.ndarray:
        """sqrt(det(J J^T)) per step (Eq. 9, corrected)."""
        return manipulability(self.jacobian)

    @cached_property
    def cond(self) -> np.ndarray:
        """sigma_max / sigma_min of J per step."""
        return condition_number(self.jacobian)

    def limit_violations(self) -> dict[str, int | float]:
        """Steps whose joint position or commanded speed lies outside the model's limits."""
        r = self.robot
        over = np.maximum(self.q - r.q_max, r.q_min - self.q)
        speed_over = np.abs(self.qd) - r.v_max
        return {
            "position_steps": int(np.any(over > 1e-9, axis=1).sum()),
            "position_worst": float(max(0.0, over.max())),  # [rad]
            "velocity_steps": int(np.any(speed_over > 1e-9, axis=1).sum()),
            "velocity_worst": float(max(0.0, speed_over.max())),  # [rad/s]
        }

    def summary(self) -> dict:
        """Summary figures of the run (JSON-ready)."""
        rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
        return {
            **self.meta,
            "robot": self.robot.name,
            "steps": len(self.q),
            "dt": self.reference.dt,
            "duration": float(len(self.q) * self.reference.dt),
            "max_e_pos": float(self.e_pos.max()),
            "rms_e_pos": rms(self.e_pos),
            "final_e_pos": float(self.e_pos[-1]),
            "max_e_ori": float(self.e_ori.max()),
            "rms_e_ori": rms(self.e_ori),
            "final_e_ori": float(self.e_ori[-1]),
            "min_manipulability": float(self.manipulability.min()),
            "max_cond": float(self.cond.max()),
            "max_joint_speed": float(np.abs(self.qd).max()),
            "median_step_us": float(np.median(self.step_us)),
            "limit_violations": self.limit_violations(),
            # Speeds of these joints are not checked: the model gave them no limit.
            "joints_without_velocity_limit": self.robot.joints_without_velocity_limit,
            "model_warnings": list(self.robot.warnings),
            **{key: record.report(self) for key, record in self.records.items()},
        }
