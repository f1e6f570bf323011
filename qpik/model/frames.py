"""Frames on the robot other than its tool: a site or a body, with its pose and Jacobian.

A :class:`Frame` reads the state of the robot's last :meth:`~qpik.model.robot.Robot.update`
(no forward kinematics of its own) and gives what a law reads of a robot: ``position``,
``rotation``, ``rotation_flat``, ``quat(out)`` and ``jacobian()``, the geometric Jacobian
``[J_p; J_o]`` (6 x n, world frame) over the robot's controlled joints. So any law
(Eq. 2, 4, 23, 26) tracks any frame: an elbow, a camera, a second tool on the chain.
"""

from __future__ import annotations

import mujoco
import numpy as np

from qpik.errors import RobotModelError
from qpik.model.robot import Robot

__all__ = ["Frame"]


class Frame:
    """A site or a body of the robot's model, seen through the robot's joints.

    Args:
        robot: The robot whose joints move the frame (its state is read, never written).
        site: A site's name; or
        body: a body's name (its frame's origin, MuJoCo's ``xpos``/``xmat``).

    Raises:
        RobotModelError: Neither or both names, a name the model does not have, or a frame
            that none of the robot's controlled joints moves.
    """

    def __init__(self, robot: Robot, site: str | None = None, body: str | None = None) -> None:
        if (site is None) == (body is None):
            raise RobotModelError("a frame is one site or one body (give exactly one name)")
        m = robot.model
        self.robot = robot
        self.n = robot.n
        self.kind = "site" if site is not None else "body"
        self.name: str = site if site is not None else body  # type: ignore[assignment]
        obj = mujoco.mjtObj.mjOBJ_SITE if site is not None else mujoco.mjtObj.mjOBJ_BODY
        self.id = mujoco.mj_name2id(m, obj, self.name)
        if self.id < 0:
            count = m.nsite if site is not None else m.nbody
            names = [(m.site(i) if site is not None else m.body(i)).name for i in range(count)]
            raise RobotModelError(
                f"robot model has no {self.kind} {self.name!r}; its "
                f"{'sites' if site is not None else 'bodies'} are: "
                f"{', '.join(n for n in names if n) or 'none'}"
            )
        d = robot.data
        if site is not None:
            self._xpos, self._xmat = d.site_xpos[self.id], d.site_xmat[self.id]
        else:
            self._xpos, self._xmat = d.xpos[self.id], d.xmat[self.id]
        self._rotation = self._xmat.reshape(3, 3)
        self._jac = np.zeros((6, m.nv))
        self._out = np.zeros((6, robot.n))
        if not self._moved_by_chain():  # is a controlled joint an ancestor of its body?
            raise RobotModelError(
                f"{self.kind} {self.name!r} is not moved by the robot's joints "
                f"({', '.join(robot.joint_names)})"
            )

    def _moved_by_chain(self) -> bool:
        m = self.robot.model
        body = m.site_bodyid[self.id] if self.kind == "site" else self.id
        chain_bodies = {int(m.jnt_bodyid[j]) for j in self.robot.joint_ids}
        while body > 0:
            if body in chain_bodies:
                return True
            body = int(m.body_parentid[body])
        return False

    def update(self, q: np.ndarray) -> None:
        """The robot's forward kinematics at ``q`` (the frame reads its state)."""
        self.robot.update(q)

    @property
    def position(self) -> np.ndarray:
        """The frame's origin [m] at the robot's last update (a live view)."""
        return self._xpos

    @property
    def rotation(self) -> np.ndarray:
        """The frame's rotation matrix (a live 3x3 view)."""
        return self._rotation

    @property
    def rotation_flat(self) -> np.ndarray:
        """The same rotation, row-major as 9 values (a live view)."""
        return self._xmat

    def quat(self, out: np.ndarray | None = None) -> np.ndarray:
        """The frame's unit quaternion ``[w, x, y, z]``: a new array, or ``out`` (4,)."""
        if out is None:
            out = np.empty(4)
        mujoco.mju_mat2Quat(out, self._xmat)
        return out

    def jacobian(self) -> np.ndarray:
        """Geometric Jacobian ``[J_p; J_o]`` (6 x n, world frame) over the robot's joints,
        at the robot's last update. Returns a buffer that the next call overwrites."""
        r = self.robot
        jacp, jacr = self._jac[:3], self._jac[3:]
        if self.kind == "site":
            mujoco.mj_jacSite(r.model, r.data, jacp, jacr, self.id)
        else:
            mujoco.mj_jacBody(r.model, r.data, jacp, jacr, self.id)
        return r.reduce_jacobian(self._jac, self._out)

    def __repr__(self) -> str:
        return f"Frame({self.kind}={self.name!r})"
