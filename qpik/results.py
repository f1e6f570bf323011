"""Per-step results of a run, their summary, and the CSV/JSON writers."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .reference import Reference
from .robot import Robot, condition_number, manipulability
from .rotations import quat_angle

__all__ = ["STEP_COLUMNS", "Results"]

#: The fixed columns of steps.csv, then q_<joint> and qd_<joint> for each joint.
STEP_COLUMNS = [
    "step", "t",
    "x_ref", "y_ref", "z_ref", "qw_ref", "qx_ref", "qy_ref", "qz_ref",
    "vx_ref", "vy_ref", "vz_ref", "wx_ref", "wy_ref", "wz_ref",
    "x", "y", "z", "qw", "qx", "qy", "qz",
    "e_pos", "e_ori", "manipulability", "cond", "step_us",
    "ep_x", "ep_y", "ep_z", "eo_1", "eo_2", "eo_3",
]  # fmt: skip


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
        }

    def step_table(self) -> tuple[list[str], np.ndarray]:
        """The steps.csv header and its rows as one float array."""
        ref = self.reference
        names = self.robot.joint_names
        header = STEP_COLUMNS + [f"q_{j}" for j in names] + [f"qd_{j}" for j in names]
        rows = np.column_stack(
            [
                np.arange(len(self.q)), self.t,
                ref.position, ref.quat, ref.linear_velocity, ref.angular_velocity,
                self.position, self.quat,
                self.e_pos, self.e_ori, self.manipulability, self.cond, self.step_us,
                self.law_error, self.q, self.qd,
            ]
        )  # fmt: skip
        return header, rows

    def write(self, out: Path) -> list[Path]:
        """Write ``summary.json`` and ``steps.csv`` into ``out``; returns the paths."""
        out.mkdir(parents=True, exist_ok=True)
        header, rows = self.step_table()
        steps = out / "steps.csv"
        with steps.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            for row in rows:
                writer.writerow([int(row[0]), *(repr(float(x)) for x in row[1:])])
        summary = out / "summary.json"
        summary.write_text(json.dumps(_json_safe(self.summary()), indent=2, allow_nan=False) + "\n")
        return [summary, steps]


def _json_safe(value):
    """Non-finite floats (e.g. cond at a singularity) as null, recursively."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
