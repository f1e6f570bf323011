"""Per-step results of a run, their summary, and the CSV/JSON writers."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from qpik.model.robot import Robot, condition_number, manipulability
from qpik.model.rotations import quat_angle
from qpik.reference import Reference

__all__ = ["QP_COLUMNS", "STEP_COLUMNS", "QPRecord", "Results", "StepLog"]

#: The fixed columns of steps.csv, then q_<joint> and qd_<joint> for each joint.
STEP_COLUMNS = [
    "step", "t",
    "x_ref", "y_ref", "z_ref", "qw_ref", "qx_ref", "qy_ref", "qz_ref",
    "vx_ref", "vy_ref", "vz_ref", "wx_ref", "wy_ref", "wz_ref",
    "x", "y", "z", "qw", "qx", "qy", "qz",
    "e_pos", "e_ori", "manipulability", "cond", "step_us",
    "ep_x", "ep_y", "ep_z", "eo_1", "eo_2", "eo_3",
]  # fmt: skip

#: Columns steps.csv gains for a QP run (after the law error, before the joints).
QP_COLUMNS = ["qd_diff", "qd_diff_rel", "n_active", "status", "solve_us"]


@dataclass
class QPRecord:
    """Per-step comparison of a QP resolver with the closed form of the same law.

    ``qd_diff = |q_dot_qp - q_dot_cf|`` [rad/s], ``qd_diff_rel`` that over
    ``max(|q_dot_cf|, 1e-6 rad/s)`` (a command at rest has no meaningful relative
    error), ``n_active`` the active bounds, ``status`` a
    :class:`~qpik.resolvers.QPStatus` value, ``solve_us`` the resolver's own time.

    Each step stores what the comparison needs (J, v, q0_dot, the bounds, the command);
    the closed forms are computed for all steps at once when first read, after the run,
    so that the loop's timed steps do not share the processor's caches with an SVD per
    step (measured: that made the QP step about 3.5 us slower).
    """

    rel_floor: ClassVar[float] = 1e-6  # [rad/s]

    n_active: np.ndarray
    status: np.ndarray
    solve_us: np.ndarray
    J: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    q0: np.ndarray = field(repr=False)
    qd: np.ndarray = field(repr=False)
    lb: np.ndarray = field(repr=False)
    ub: np.ndarray = field(repr=False)
    closed_form: Any = field(default=None, repr=False)  # resolver.closed_form_batch

    @classmethod
    def empty(cls, steps: int, n: int, m: int = 6) -> QPRecord:
        return cls(
            np.zeros(steps, dtype=np.int64), np.zeros(steps, dtype=np.int64),
            np.zeros(steps), np.zeros((steps, m, n)), np.zeros((steps, m)),
            np.zeros((steps, n)), np.zeros((steps, n)), np.zeros((steps, n)),
            np.zeros((steps, n)),
        )  # fmt: skip

    def record(self, k: int, qd: np.ndarray, problem, resolver) -> None:
        """Row k from the command, the law's problem and the resolver's state."""
        self.J[k] = problem.J
        self.v[k] = problem.v
        self.q0[k] = resolver.last_q0
        self.qd[k] = qd
        self.lb[k], self.ub[k] = resolver.last_bounds
        self.n_active[k] = resolver.n_active
        self.status[k] = int(resolver.status)
        self.solve_us[k] = resolver.solve_ns / 1e3
        self.closed_form = resolver.closed_form_batch

    @cached_property
    def qd_closed_form(self) -> np.ndarray:
        """The closed-form velocity of the same law at each step (N, n) [rad/s]."""
        return self.closed_form(self.J, self.v, self.q0)

    @cached_property
    def qd_diff(self) -> np.ndarray:
        return np.linalg.norm(self.qd - self.qd_closed_form, axis=1)

    @cached_property
    def qd_diff_rel(self) -> np.ndarray:
        norm = np.linalg.norm(self.qd_closed_form, axis=1)
        return self.qd_diff / np.maximum(norm, self.rel_floor)

    @cached_property
    def constrained(self) -> np.ndarray:
        """Steps with an active bound, a closed form outside the bounds, or no QP solution."""
        cf = self.qd_closed_form
        outside = np.any((cf < self.lb - 1e-9) | (cf > self.ub + 1e-9), axis=1)
        return (self.n_active > 0) | outside | (self.status >= 2)

    def summary(self) -> dict:
        """Differences where no bound was active and over all steps; steps per status.

        A step counts as unconstrained when no bound is active at the QP's solution and
        the closed-form velocity lies inside the bounds (then the two must agree); this
        does not depend on how closely a solver approaches an active bound.
        """
        from qpik.resolvers import STATUS_NAMES

        free = ~self.constrained
        out: dict = {}
        for label, mask in (("inactive", free), ("all", np.ones_like(free))):
            for key in ("qd_diff", "qd_diff_rel"):
                values = getattr(self, key)[mask]
                out[f"max_{key}_{label}"] = float(values.max()) if values.size else None
                out[f"median_{key}_{label}"] = float(np.median(values)) if values.size else None
        out["steps_inactive"] = int(free.sum())
        out["status_counts"] = {
            name: int(np.count_nonzero(self.status == code)) for code, name in STATUS_NAMES.items()
        }
        out["median_solve_us"] = float(np.median(self.solve_us))
        return out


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
    qp: QPRecord | None = None
    physics: Any = None  # a qpik.run.physics.PhysicsRecord for physics runs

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
            **({"qp": self.qp.summary()} if self.qp is not None else {}),
            **({"physics": self.physics.summary(self.qd)} if self.physics is not None else {}),
        }

    def step_table(self) -> tuple[list[str], list[np.ndarray]]:
        """The steps.csv header and its columns (the QP's status as names)."""
        ref = self.reference
        names = self.robot.joint_names
        header = list(STEP_COLUMNS)
        cols = [
            np.arange(len(self.q)), self.t,
            *ref.position.T, *ref.quat.T, *ref.linear_velocity.T, *ref.angular_velocity.T,
            *self.position.T, *self.quat.T,
            self.e_pos, self.e_ori, self.manipulability, self.cond, self.step_us,
            *self.law_error.T,
        ]  # fmt: skip
        if self.qp is not None:
            from qpik.resolvers import STATUS_NAMES

            header += QP_COLUMNS
            status = np.array([STATUS_NAMES[int(s)] for s in self.qp.status])
            qp = self.qp
            cols += [qp.qd_diff, qp.qd_diff_rel, qp.n_active, status, qp.solve_us]
        header += [f"q_{j}" for j in names] + [f"qd_{j}" for j in names]
        cols += [*self.q.T, *self.qd.T]
        if self.physics is not None:  # measured velocity and servo torque next to the command
            header += [f"qv_{j}" for j in names] + [f"tau_{j}" for j in names]
            header += [f"qm_{j}" for j in names]
            cols += [*self.physics.qvel.T, *self.physics.actuator_force.T]
            cols += [*self.physics.q_measured.T]
            if self.physics.controllers is not None:
                header.append("controller")
                labels = [*self.physics.controllers, "none"]
                cols.append(np.array([labels[i] for i in self.physics.active]))
        return header, cols

    def write(self, out: Path) -> list[Path]:
        """Write ``summary.json`` and ``steps.csv`` into ``out``; returns the paths."""
        out.mkdir(parents=True, exist_ok=True)
        header, cols = self.step_table()
        # Shortest round-trip text per float (repr), integers and names as they are.
        text = [
            c.astype(str) if c.dtype.kind in "iuU" else list(map(repr, c.tolist())) for c in cols
        ]
        steps = out / "steps.csv"
        with steps.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(header)
            writer.writerows(zip(*text, strict=True))
        summary = out / "summary.json"
        summary.write_text(json.dumps(_json_safe(self.summary()), indent=2, allow_nan=False) + "\n")
        return [summary, steps]


class StepLog:
    """Per-step arrays of a run, allocated once; :meth:`record` fills row k from the
    controller and robot state after the step; :meth:`results` wraps them up. Shared by
    the kinematic loop and the physics loop."""

    def __init__(self, steps: int, n: int, qp: bool) -> None:
        self.q = np.empty((steps, n))
        self.qd = np.empty((steps, n))
        self.position = np.empty((steps, 3))
        self.quat = np.empty((steps, 4))
        self.law_error = np.empty((steps, 6))
        self.jacobian = np.empty((steps, 6, n))
        self.step_ns = np.empty(steps, dtype=np.int64)
        self.qp = QPRecord.empty(steps, n) if qp else None

    def record(
        self, k: int, q: np.ndarray, qd: np.ndarray, robot: Robot, error: np.ndarray
    ) -> None:
        """Row k: joints, command, the robot's current end-effector pose and Jacobian
        (update the robot to the state to record first), the law's error."""
        self.q[k] = q
        self.qd[k] = qd
        self.position[k] = robot.position
        self.quat[k] = robot.quat()
        self.law_error[k] = error
        self.jacobian[k] = robot.jacobian()

    def results(
        self,
        robot: Robot,
        reference: Reference,
        q_final: np.ndarray,
        meta: dict,
        physics: Any = None,
    ) -> Results:
        return Results(
            robot=robot,
            reference=reference,
            q=self.q,
            qd=self.qd,
            position=self.position,
            quat=self.quat,
            law_error=self.law_error,
            jacobian=self.jacobian,
            step_us=self.step_ns / 1e3,
            q_final=q_final,
            meta=meta,
            qp=self.qp,
            physics=physics,
        )


def _json_safe(value):
    """Non-finite floats (e.g. cond at a singularity) as null, recursively."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
