"""Frames on the robot other than its tool: a site or a body, with its pose and Jacobian.

A :class:`Frame` reads the state of the robot's last :meth:`~qpik.model.robot.Robot.update`
(no forward kinematics of its own) and gives what a law reads of a robot: ``position``,
``rotation``, ``rotation_flat``, ``quat(out)`` and ``jacobian()``, the geometric Jacobian
``[J_p; J_o]`` (6 x n, world frame) over the robot's controlled joints. So any law
(Eq. 2, 4, 23, 26) tracks any frame: an elbow, a camera, a second tool on the chain.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from qpik.errors import RobotModelError
from qpik.model.robot import Robot

__all__ = ["Frame", "GoalError"]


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
        r.com_ready()
        jacp, jacr = self._jac[:3], self._jac[3:]
        if self.kind == "site":
            mujoco.mj_jacSite(r.model, r.data, jacp, jacr, self.id)
        else:
            mujoco.mj_jacBody(r.model, r.data, jacp, jacr, self.id)
        return r.reduce_jacobian(self._jac, self._out)

    def __repr__(self) -> str:
        return f"Frame({self.kind}={self.name!r})"


class GoalError:
    """How far a frame is from a goal pose, on the rows a task keeps (1/0 of
    ``[x, y, z, rx, ry, rz]``), in world axes or in the frame's own (``local``).

    World axes: ``|kept_p * (p_g - p)|`` [m] and the angle between the orientations [rad]
    (NaN without orientation rows). The frame's axes: ``|kept_p * R^T (p_g - p)|`` and
    ``|kept_o * w|``, ``w`` the rotation vector of ``q^-1 q_g`` (the turn left to the goal,
    in the frame's axes), so that a tool free about its own approach axis has reached a
    goal turned about it. Buffers allocated once; reads the robot's last update.
    """

    def __init__(self, frame: Robot | Frame, kept: np.ndarray, local: bool = False) -> None:
        self.frame, self.local = frame, local
        self.kept = np.asarray(kept, dtype=float)
        self._orientation = bool(self.kept[3:].any())
        self._q, self._qi, self._qr = np.empty(4), np.empty(4), np.empty(4)
        self._w, self._d = np.empty(3), np.empty(3)

    def __call__(self, position: np.ndarray, quat: np.ndarray) -> tuple[float, float]:
        """``(e_pos [m], e_ori [rad])`` to the goal ``position``, ``quat`` ``[w, x, y, z]``."""
        frame, kept, d = self.frame, self.kept, self._d
        np.subtract(position, frame.position, out=d)
        if self.local:
            d = frame.rotation.T @ d
        d *= kept[:3]
        e_pos = math.sqrt(float(d @ d))
        if not self._orientation:
            return e_pos, math.nan
        frame.quat(self._q)
        mujoco.mju_negQuat(self._qi, self._q)
        mujoco.mju_mulQuat(self._qr, self._qi, np.ascontiguousarray(quat, dtype=float))
        if not self.local:  # the angle of q^-1 q_g, as quat_angle (accurate near 0)
            v = self._qr[1:]
            return e_pos, 2.0 * math.atan2(math.sqrt(float(v @ v)), abs(float(self._qr[0])))
        mujoco.mju_quat2Vel(self._w, self._qr, 1.0)
        self._w *= kept[3:]
        return e_pos, math.sqrt(float(self._w @ self._w))
