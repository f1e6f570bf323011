"""The floor of a control step: what any task-space IK step on a MuJoCo model must spend.

Three MuJoCo calls give the tool's pose and Jacobian (``mj_kinematics``, ``mj_comPos``,
``mj_jacSite``), and one DAQP solve of a box-bounded QP over the joint velocities (through
its C API, :class:`~qpik.resolvers.qp.backends.daqp_api.Workspace`) gives a command inside
the velocity limits. :class:`FloorDriver` does exactly that and nothing else (no law, no
error, no record of its own), on the same stepper and plant as every benchmark case, so
that ``QP step / floor`` says how close qpik's step is to the least a step can cost
(issue 38's target: at most 1.5x).
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from qpik.model.robot import Robot
from qpik.resolvers.qp.backends.daqp_api import UPDATE_COST_LINEAR, Workspace, available

__all__ = ["FloorDriver"]


class FloorDriver:
    """The three MuJoCo calls and one DAQP box-QP solve per step: ``min 1/2 ||x||^2 -
    (J^T e_z)^T x`` inside ``|x| <= v_max`` (a cost that moves with the arm, so DAQP
    solves afresh each step; the command is small and the arm drifts slowly)."""

    controller = None

    def __init__(self, robot: Robot, q0: np.ndarray) -> None:
        lib = available()
        if lib is None:
            raise RuntimeError("the floor case needs DAQP's C API (daqp 0.11)")
        self.robot = robot
        self.model, self.data = robot.model, robot.data
        self.site = robot.site_id
        self.jac = np.zeros((3, self.model.nv))  # [m/rad] the tool's linear Jacobian
        self.jacr = np.zeros((3, self.model.nv))
        self.dofs = robot.dof_idx[2]  # the column the cost reads (any one joint)
        self.qp = Workspace(lib, robot.n, 0)
        self.qp.box[0], self.qp.box[1] = -robot.v_max, robot.v_max  # [rad/s]
        self.qp.solve(0)  # DAQP's set-up, once
        self.solve_ns = 0

    def reset(self) -> None:
        return None

    def update(
        self, q: np.ndarray, qvel: np.ndarray, k: int, t: float, period: float
    ) -> np.ndarray:
        m, d = self.model, self.data
        d.qpos[self.robot.qpos_idx] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, self.jac, self.jacr, self.site)
        t0 = time.perf_counter_ns()
        self.qp.f[0] = -1e-3 * self.jac[2, self.dofs]  # the one number the cost takes
        self.qp.solve(UPDATE_COST_LINEAR)
        self.solve_ns = time.perf_counter_ns() - t0
        return self.qp.x

    def problem(self) -> None:
        return None
