"""The robot: a MuJoCo model, its kinematic chain to one site, and its limits.

This is the only module that calls MuJoCo's kinematics. Everything is expressed in the
world frame; Jacobian rows are ``[linear; angular]`` (geometric Jacobian, Eq. 20-21).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from qpik.errors import InvalidArgument, RobotModelError
from qpik.model._mujoco_call import kinematics_address
from qpik.model.chain import find_mimics, named_joints, set_mimics, union_of_chains, view_mimics
from qpik.model.limits import (
    ACCELERATION_LIMIT_PREFIX,
    BRAKING_LEGACY_PREFIX,
    JERK_LIMIT_PREFIX,
    VELOCITY_LIMIT_PREFIX,
    braking_limits,
    numeric_limits,
    override_velocity_limits,
)
from qpik.model.limits import velocity_limits as model_velocity_limits
from qpik.model.loading import (
    BUILTIN_ROBOTS,
    FRAME_SITE,
    RobotSpec,
    builtin_robot_path,
    compile_spec,
    load_spec,
    model_error,
)
from qpik.model.measures import condition_number, manipulability
from qpik.model.rotations import euler_rate_matrix, quat2eul, quat_mul

__all__ = [
    "BUILTIN_ROBOTS",
    "FRAME_SITE",
    "VELOCITY_LIMIT_PREFIX",
    "Robot",
    "RobotSpec",
    "builtin_robot_path",
    "condition_number",
    "load_spec",
    "manipulability",
    "model_error",
]


class Robot:
    """A serial chain from the world to an end-effector site of a MuJoCo model.

    The controlled joints are the hinge and slide joints on the path from the site's body
    to the world, in model order. Any other joint stays at its ``qpos0``.

    Args:
        model: Path to an MJCF file, or an already loaded ``mujoco.MjModel``.
        site: Name of the end-effector site.
        base_position: World position of the chain's root body's frame [m]. ``None``
            keeps the model's. The seed's ``zoffset`` is ``[0, 0, zoffset]`` here.
        base_quat: World orientation ``[w, x, y, z]`` of the root body's frame, composed
            in front of the model's own root body orientation.
        name: A display name (defaults to the model's name).
        frame: ``(body, offset [m])``: add the site :data:`FRAME_SITE` there (for a model
            without a tool site, e.g. a URDF) and use it; ``site`` is then ignored.
        velocity_limits: [rad/s] per joint (a sequence in chain order, or a dict by joint
            name) replacing the model's.
        obstacles: :class:`~qpik.model.collision.Obstacle` geoms added to the world body
            (a model file only).
        packages: A URDF's ROS packages, NAME -> folder (besides ``ROS_PACKAGE_PATH`` and
            the folders above the file).
        chains: More frames (sites or bodies) whose chains' joints it also controls (a
            second arm's tool, a task's frame): the joints are the union, and the base
            pose moves every chain's root body.
        joints: The controlled joints by name, instead of the chains' (the tool and the
            ``chains`` must be moved by them).

    Raises:
        RobotModelError: The file cannot be read, the site does not exist, or the chain
            holds a free or ball joint.
    """

    def __init__(
        self,
        model: str | Path | mujoco.MjModel,
        site: str,
        base_position: np.ndarray | None = None,
        base_quat: np.ndarray | None = None,
        name: str | None = None,
        frame: tuple[str, tuple[float, float, float]] | None = None,
        velocity_limits: list[float] | dict[str, float] | None = None,
        obstacles: Sequence = (),
        packages: dict[str, Path] | None = None,
        chains: Sequence[str] = (),
        joints: Sequence[str] | None = None,
    ) -> None:
        self.frame = frame
        self.obstacles = tuple(obstacles)
        self.packages = packages
        #: What loading the model dropped or assumed (one line each), for the user.
        self.warnings: list[str] = []
        #: Links whose inertia qpik replaced (:func:`~qpik.model.loading.compile_spec`).
        self.repaired_inertias: list[str] = []
        if isinstance(model, mujoco.MjModel):
            if obstacles:
                raise RobotModelError("obstacles are added to a model file, not a compiled model")
            self.model = model
            self.path: Path | None = None
        else:
            if not isinstance(model, str | Path):
                raise RobotModelError(
                    f"Robot: model must be a file path or a mujoco.MjModel, got {type(model).__name__}"
                )
            path = Path(model)
            if not path.is_file():
                raise RobotModelError(f"robot model file not found: {path}")
            spec = load_spec(path, frame, self.obstacles, packages, self.warnings)
            self.model, self.repaired_inertias = compile_spec(spec, path, self.warnings)
            self.path = path
            if frame is not None:
                site = FRAME_SITE
        m = self.model
        self.name = name or m.names[: m.names.find(b"\0")].decode() or "robot"
        self.site_name = site
        self.site_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        if self.site_id < 0:
            sites = [m.site(i).name for i in range(m.nsite)]
            raise RobotModelError(
                f"robot model has no site {site!r}; its sites are: {', '.join(sites) or 'none'}"
            )
        #: The frames of the robot's chains: its tool's site first, then ``chains``.
        self.chain_sites = [site, *chains]
        if joints is not None:
            self.joint_ids = named_joints(m, joints)
        else:
            self.joint_ids = union_of_chains(m, self.chain_sites)
        #: Joints that follow another (a URDF's <mimic>, MuJoCo's joint equality):
        #: (name, qpos address, dof address, master's chain index or -1, y0, x0, coefficients).
        self.joint_ids, self.mimics = find_mimics(m, self.joint_ids)
        if not self.joint_ids:
            raise RobotModelError(f"site {site!r} is not moved by any hinge or slide joint")
        self.joint_names = [m.joint(j).name or f"joint{j}" for j in self.joint_ids]
        self.qpos_idx = np.array([m.jnt_qposadr[j] for j in self.joint_ids])
        self.dof_idx = np.array([m.jnt_dofadr[j] for j in self.joint_ids])
        self.n = len(self.joint_ids)
        limited = np.array([bool(m.jnt_limited[j]) for j in self.joint_ids])
        rng = np.array([m.jnt_range[j] for j in self.joint_ids], dtype=float)
        self.q_min = np.where(limited, rng[:, 0], -np.inf)  # [rad]
        self.q_max = np.where(limited, rng[:, 1], np.inf)  # [rad]
        for name, (lo, hi) in zip(self.joint_names, rng, strict=True):
            if lo > hi:  # MuJoCo would load it as an unlimited joint, without a word
                raise RobotModelError(
                    f"joint {name!r}: its range [{lo:.6g}, {hi:.6g}] has min above max"
                )
        m, names = self.model, self.joint_names
        self.v_max = model_velocity_limits(m, names, self.path)  # [rad/s] (inf: none given)
        self.a_max = numeric_limits(
            m, names, ACCELERATION_LIMIT_PREFIX, "acceleration"
        )  # [rad/s^2]
        self.j_max = numeric_limits(m, names, JERK_LIMIT_PREFIX, "jerk")  # [rad/s^3]
        #: Per joint (deceleration [rad/s^2], offset [rad/s], q_lower, q_upper [rad]) of a
        #: position-dependent velocity limit, ``min(v_max, max(0, -offset + sqrt(2
        #: deceleration (q_upper - q))))`` above and its mirror below; None where the model
        #: gives none (every joint or none).
        self.braking = braking_limits(m, names)
        self.braking_legacy = braking_limits(m, names, BRAKING_LEGACY_PREFIX)  # (older images)
        if velocity_limits is not None:
            override_velocity_limits(self.v_max, self.joint_names, velocity_limits)
        if base_position is not None or base_quat is not None:
            self._set_base(base_position, base_quat)

        self.data = mujoco.MjData(m)
        self._scratch = mujoco.MjData(m)
        # Preallocated Jacobian buffers: mj_jacSite writes 3 x nv blocks.
        self._jac = np.zeros((6, m.nv))
        self._jacp = self._jac[:3]
        self._jacr = self._jac[3:]
        self._contiguous = bool(
            np.array_equal(self.dof_idx, np.arange(self.n)) and m.nv == self.n and not self.mimics
        )
        self._slopes = np.zeros(len(self.mimics))  # d q_mimic / d q_master at the last update
        self._jred = np.zeros((6, self.n))  # the Jacobian with the mimics folded in
        # Views into MuJoCo's arrays (fixed buffers), made once for the per-step path.
        self._qpos = self.data.qpos[: self.n] if self._qpos_contiguous() else None
        #: Whether ``mj_comPos`` is still to run for the last update (the Jacobians need
        #: it; the stack's compiled rows build theirs from ``mj_kinematics``' joint axes):
        #: a cell, which a compiled step that updates the robot itself sets too.
        self._com_stale = np.ones(1, dtype=np.int64)
        self._site_xpos = self.data.site_xpos[self.site_id]
        self._site_xmat = self.data.site_xmat[self.site_id]
        self._rotation = self._site_xmat.reshape(3, 3)
        self.update(self.q_home())

    # ------------------------------------------------------------------ set-up
    def _set_mimics(self, qpos: np.ndarray, q: np.ndarray, slopes: np.ndarray) -> None:
        set_mimics(self.mimics, qpos, q, slopes)

    def fill_qpos(self, qpos: np.ndarray, q: np.ndarray) -> None:
        """Write the chain's ``q`` [rad] into a MuJoCo ``qpos`` of this model, every mimic
        joint where its master puts it (a gripper's other finger too): for a view of the
        arm, e.g. the Rerun recording's."""
        qpos[self.qpos_idx] = q
        mimics = [*self.mimics, *view_mimics(self.model, self.joint_ids)]
        set_mimics(mimics, qpos, q, np.zeros(len(mimics)))

    def reduce_jacobian(
        self, full: np.ndarray, out: np.ndarray, slopes: np.ndarray | None = None
    ) -> np.ndarray:
        """``out`` (k x n): the columns of a k x nv Jacobian ``full`` for the chain's joints,
        a mimic joint's column added to its master's, times its slope (``slopes``, default:
        those of the last :meth:`update`)."""
        np.take(full, self.dof_idx, axis=1, out=out)
        slopes = self._slopes if slopes is None else slopes
        for k, (_n, _adr, dof, master, _y0, _x0, _c) in enumerate(self.mimics):
            if master >= 0:
                out[:, master] += slopes[k] * full[:, dof]
        return out

    def _qpos_contiguous(self) -> bool:
        return bool(np.array_equal(self.qpos_idx, np.arange(self.n)))

    @property
    def joints_without_velocity_limit(self) -> list[str]:
        """Chain joints whose velocity is unlimited (the model gave no limit)."""
        return [n for n, v in zip(self.joint_names, self.v_max, strict=True) if not np.isfinite(v)]

    def _set_base(self, position: np.ndarray | None, quat: np.ndarray | None) -> None:
        m = self.model
        p = np.zeros(3) if position is None else np.asarray(position, dtype=float)
        qb = np.array([1.0, 0, 0, 0]) if quat is None else np.asarray(quat, dtype=float)
        qb = qb / np.linalg.norm(qb)
        rotated = np.zeros(3)
        roots = {int(m.body_rootid[m.jnt_bodyid[j]]) for j in self.joint_ids}
        roots.add(int(m.body_rootid[m.site_bodyid[self.site_id]]))
        for root in sorted(roots):  # the root body of every chain
            mujoco.mju_rotVecQuat(rotated, m.body_pos[root].copy(), qb)  # about the world's
            m.body_pos[root] = p + rotated  # origin: the chains keep their relative poses
            m.body_quat[root] = quat_mul(qb, m.body_quat[root])

    # ------------------------------------------------------------ kinematics
    def q_home(self) -> np.ndarray:
        """The model's ``qpos0`` restricted to the chain joints."""
        return self.model.qpos0[self.qpos_idx].copy()

    def update(self, q: np.ndarray) -> None:
        """Set the joint vector and compute forward kinematics (site pose, Jacobian inputs).

        Raises:
            InvalidArgument: ``q`` is not ``n`` joint positions [rad].
        """
        try:  # free on the happy path
            if self._qpos is not None:
                self._qpos[:] = q
            else:
                self.data.qpos[self.qpos_idx] = q
        except (TypeError, ValueError):
            raise InvalidArgument(
                f"Robot.update: q must be {self.n} joint positions [rad], got "
                f"{type(q).__name__} of shape {np.shape(q)}"
            ) from None
        if self.mimics:
            self._set_mimics(self.data.qpos, q, self._slopes)
        mujoco.mj_kinematics(self.model, self.data)
        self._com_stale[0] = 1  # (mj_comPos when a Jacobian is first asked for: com_ready)

    def kinematics_call(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """What a compiled step needs to run :meth:`update` itself: MuJoCo's ``qpos[:n]``
        (a live view, where the step writes ``q``), int64 ``[address of mj_kinematics,
        mjModel, mjData]`` (:mod:`qpik.model._mujoco_call`) and the cell the step sets to
        1 after the call (``mj_comPos`` is then due, :meth:`com_ready`); None where update
        does more (mimic joints, a chain whose joints are not MuJoCo's first ``n``) or the
        function is not found."""
        fn = kinematics_address()
        if fn == 0 or self.mimics or self._qpos is None:
            return None
        addresses = np.array([fn, self.model._address, self.data._address], np.int64)
        return self._qpos, addresses, self._com_stale

    def com_ready(self) -> None:
        """Run ``mj_comPos`` for the last :meth:`update` if it has not run yet: what
        ``mj_jacSite`` and ``mj_jacBody`` need (without it they return zeros). The
        Jacobians here call it; so must any other reader of ``cdof`` or ``subtree_com``."""
        if self._com_stale[0]:
            mujoco.mj_comPos(self.model, self.data)
            self._com_stale[0] = 0

    @property
    def position(self) -> np.ndarray:
        """End-effector position [m] at the last :meth:`update` (a live view)."""
        return self._site_xpos

    @property
    def rotation(self) -> np.ndarray:
        """End-effector rotation matrix at the last :meth:`update` (a live 3x3 view)."""
        return self._rotation

    @property
    def rotation_flat(self) -> np.ndarray:
        """The same rotation, row-major as 9 values (MuJoCo's own array, a live view)."""
        return self._site_xmat

    def quat(self, out: np.ndarray | None = None) -> np.ndarray:
        """End-effector unit quaternion ``[w, x, y, z]`` at the last :meth:`update`.

        Returns a new array, or ``out`` (4,) written in place: a per-step caller passes
        a buffer of its own, so no value anyone keeps is overwritten by a later call.
        """
        if out is None:
            out = np.empty(4)
        mujoco.mju_mat2Quat(out, self._site_xmat)
        return out

    def jacobian(self) -> np.ndarray:
        """Geometric Jacobian ``[J_p; J_o]`` (6 x n, world frame) at the last update.

        Returns a buffer that the next call overwrites.
        """
        self.com_ready()
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site_id)
        if self._contiguous:
            return self._jac
        if self.mimics:
            return self.reduce_jacobian(self._jac, self._jred)
        return self._jac[:, self.dof_idx]

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forward kinematics ``k(q)``: (position [m], quaternion ``[w, x, y, z]``), copies."""
        self.update(q)
        return self.position.copy(), self.quat()

    def jacobian_at(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian at ``q`` computed on scratch data (the state is untouched)."""
        d = self._scratch
        d.qpos[self.qpos_idx] = q
        slopes = self._slopes.copy()
        if self.mimics:
            self._set_mimics(d.qpos, q, slopes)
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        jac = np.zeros((6, self.model.nv))
        mujoco.mj_jacSite(self.model, d, jac[:3], jac[3:], self.site_id)
        return self.reduce_jacobian(jac, np.empty((6, self.n)), slopes)

    def analytical_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Analytical Jacobian ``J_A = d k(q) / dq`` for ``x = [p; phi_ZYX]`` (Eq. 3).

        ``J_A = blkdiag(I, T(phi)^-1) J`` with ``T`` from
        :func:`qpik.model.rotations.euler_rate_matrix`; undefined at pitch ``+-pi/2``.
        """
        _p, quat = self.fk(q)
        J = self.jacobian().copy()
        T = euler_rate_matrix(quat2eul(quat))
        J[3:] = np.linalg.solve(T, J[3:])
        return J

    @property
    def serial_hinges(self) -> bool:
        """Whether the chain is hinge joints only, each moving the next (then
        :func:`qpik.model.jacobian_derivative.jacobian_derivative` applies)."""
        m = self.model
        if self.mimics:  # a mimic joint's column rides on its master's
            return False
        if any(int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE) for j in self.joint_ids):
            return False
        bodies = [int(m.jnt_bodyid[j]) for j in self.joint_ids]
        for parent, child in itertools.pairwise(bodies):
            b = child
            while b > 0 and b != parent:
                b = int(m.body_parentid[b])
            if b != parent:
                return False
        return True

    def outside_limits(self, q: np.ndarray, tol: float = 0.0) -> str:
        """The joints of ``q`` outside the position limits (widened by ``tol``), each with
        its value and limits, e.g. ``elbow_joint 3.5 outside [-3.142, 3.142] rad``; ``""``
        when all are inside."""
        bad = [
            f"{name} {v:.4g} outside [{lo:.4g}, {hi:.4g}] rad"
            for name, v, lo, hi in zip(self.joint_names, q, self.q_min, self.q_max, strict=True)
            if not lo - tol <= v <= hi + tol
        ]
        return "; ".join(bad)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, site={self.site_name!r}, n={self.n})"
