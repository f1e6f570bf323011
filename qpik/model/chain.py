"""The robot's kinematic chain in its model: the joints from the world to the tool's site,
and the mimic joints among them (a URDF's ``<mimic>``), which follow their master."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from qpik.errors import RobotModelError

__all__ = ["Mimic", "chain_joints", "find_mimics", "union_of_chains"]

#: A mimic joint: (name, qpos address, dof address, its master's index on the chain or -1,
#: its qpos0, the master's qpos0, MuJoCo's polynomial coefficients (5,)).
Mimic = tuple[str, int, int, int, float, float, np.ndarray]


def union_of_chains(m: mujoco.MjModel, sites: Sequence[str]) -> list[int]:
    """The joints of the chains from the world to each site (the tool's first, the others
    a robot's ``chains``: a two-arm model's second tool), their union in model order.

    Raises:
        RobotModelError: A chain site the model does not have (the sites listed), or a free
            or ball joint on a chain.
    """
    joints: set[int] = set()
    for name in sites:
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            names = [m.site(k).name for k in range(m.nsite)]
            raise RobotModelError(
                f"robot.chains: the model has no site {name!r}; its sites are: "
                f"{', '.join(names) or 'none'}"
            )
        joints.update(chain_joints(m, sid, name))
    return sorted(joints)


def chain_joints(m: mujoco.MjModel, site_id: int, site_name: str) -> list[int]:
    """The joints from the world to site ``site_id``, in model order (hinge and slide only).

    Raises:
        RobotModelError: A free joint (a floating base) or a ball joint on the chain.
    """
    joints: list[int] = []
    body = int(m.site_bodyid[site_id])
    while body > 0:
        for j in range(m.body_jntadr[body], m.body_jntadr[body] + m.body_jntnum[body]):
            jtype = int(m.jnt_type[j])
            if jtype == int(mujoco.mjtJoint.mjJNT_FREE):
                raise RobotModelError(
                    f"joint {m.joint(j).name!r} makes the base float (a free joint): qpik "
                    "controls fixed-base arms; fix the base (drop the URDF's floating "
                    "joint or the MJCF's freejoint)"
                )
            if jtype == int(mujoco.mjtJoint.mjJNT_BALL):
                kind = "ball"
                raise RobotModelError(
                    f"joint {m.joint(j).name!r} on the chain to site {site_name!r} is a "
                    f"{kind} joint; qpik controls hinge and slide joints only"
                )
            joints.append(j)
        body = int(m.body_parentid[body])
    return sorted(joints)


def find_mimics(m: mujoco.MjModel, chain_ids: Sequence[int]) -> tuple[list[int], list[Mimic]]:
    """Take the chain's joints that an active joint equality ties to another (a URDF
    ``<mimic>``: ``q = offset + multiplier q_master``; MuJoCo's polynomial in general)
    out of the controlled joints: they follow their master (or their constant, when the
    master is not on the chain) in :meth:`~qpik.model.robot.Robot.update` and in the Jacobian's columns. Returns the
    controlled joints and the mimics."""
    chain = list(chain_ids)
    mimics: list[Mimic] = []
    tied = {}
    for i in range(m.neq):
        if int(m.eq_type[i]) != int(mujoco.mjtEq.mjEQ_JOINT) or not m.eq_active0[i]:
            continue
        j1, j2 = int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
        if j1 in chain:
            tied[j1] = (j2, m.eq_data[i, :5].copy())
    if not tied:
        return chain, mimics
    free = [j for j in chain if j not in tied]
    for j1, (j2, coef) in tied.items():
        if j2 in tied:
            raise RobotModelError(
                f"joint {m.joint(j1).name!r} mimics {m.joint(j2).name!r}, which mimics "
                "another: qpik follows one level of mimic joints"
            )
        master = free.index(j2) if j2 in free else -1
        x0 = float(m.qpos0[m.jnt_qposadr[j2]]) if j2 >= 0 else 0.0
        mimics.append(
            (m.joint(j1).name, int(m.jnt_qposadr[j1]), int(m.jnt_dofadr[j1]), master,
             float(m.qpos0[m.jnt_qposadr[j1]]), x0, coef)
        )  # fmt: skip
    return free, mimics
