"""A run's files for programs: ``steps.csv`` (one row per control step) and
``summary.json``."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from qpik._json import json_safe
from qpik.record.results import Results
from qpik.stack.level import LEVEL_STATUS
from qpik.stack.record import StackRecord

__all__ = [
    "COLLISION_COLUMNS",
    "QP_COLUMNS",
    "SAFETY_COLUMNS",
    "STEP_COLUMNS",
    "json_safe",
    "step_table",
    "write_results",
]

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
#: Columns steps.csv gains with a safety filter (after the QP's, before the joints).
SAFETY_COLUMNS = ["safety", "safety_scale"]
#: Columns steps.csv gains with a collision block: the closest pair and its distance [m].
COLLISION_COLUMNS = ["min_distance", "closest_pair"]


def step_table(results: Results) -> tuple[list[str], list[np.ndarray]]:
    """The steps.csv header and its columns (the QP's status as names)."""
    ref = results.reference
    names = results.robot.joint_names
    header = list(STEP_COLUMNS)
    cols = [
        np.arange(len(results.q)), results.t,
        *ref.position.T, *ref.quat.T, *ref.linear_velocity.T, *ref.angular_velocity.T,
        *results.position.T, *results.quat.T,
        results.e_pos, results.e_ori, results.manipulability, results.cond, results.step_us,
        *results.law_error.T,
    ]  # fmt: skip
    if results.qp is not None:
        header += QP_COLUMNS
        qp = results.qp
        cols += [qp.qd_diff, qp.qd_diff_rel, qp.n_active, qp.names, qp.solve_us]
        if isinstance(qp, StackRecord):  # a stack: each task's errors (qpik.stack.record)
            for (task, error), values in qp.series().items():
                header.append(f"task_{task}_{error}")
                cols.append(values)
            for priority, codes in qp.level_series().items():  # each level's outcome
                header.append(f"level{priority}_status")
                cols.append(np.array(LEVEL_STATUS)[codes])
    if results.safety is not None:  # the safety filter's status and scale
        header += SAFETY_COLUMNS
        cols += [results.safety.names, results.safety.scale]
    if results.collision is not None:
        header += COLLISION_COLUMNS
        cols += [results.collision.distance, results.collision.pair_names]
    header += [f"q_{j}" for j in names] + [f"qd_{j}" for j in names]
    cols += [*results.q.T, *results.qd.T]
    if results.physics is not None:  # measured velocity and servo torque next to the command
        header += [f"qv_{j}" for j in names] + [f"tau_{j}" for j in names]
        header += [f"qm_{j}" for j in names]
        cols += [*results.physics.qvel.T, *results.physics.actuator_force.T]
        cols += [*results.physics.q_measured.T]
        if results.physics.controllers is not None and results.physics.active is not None:
            header.append("controller")
            labels = [*results.physics.controllers, "none"]
            cols.append(np.array([labels[i] for i in results.physics.active]))
    return header, cols


def write_results(results: Results, out: str | Path) -> list[Path]:
    """Write ``summary.json`` and ``steps.csv`` into ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    header, cols = step_table(results)
    # Shortest round-trip text per float (repr), integers and names as they are.
    text = [c.astype(str) if c.dtype.kind in "iuU" else list(map(repr, c.tolist())) for c in cols]
    steps = out / "steps.csv"
    with steps.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(zip(*text, strict=True))
    summary = out / "summary.json"
    summary.write_text(json.dumps(json_safe(results.summary()), indent=2, allow_nan=False) + "\n")
    return [summary, steps]
