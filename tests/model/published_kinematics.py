"""The vendors' published kinematics, written independently of the MJCF files.

* UR10 (CB series): Universal Robots' standard DH parameters, as published in
  ros-industrial/universal_robot, ur_description/config/ur10/default_kinematics.yaml.
* Sawyer: the joint origins of RethinkRobotics/sawyer_robot,
  sawyer_description/urdf/sawyer_base.urdf.xacro (URDF rpy convention, R = Rz Ry Rx),
  and the equivalent standard DH table in Sawyer's own joint angles.
"""

from __future__ import annotations

import numpy as np

PI = np.pi

#: (theta offset, d, a, alpha) per joint, standard DH.
UR10_DH = [
    (0.0, 0.1273, 0.0, PI / 2),
    (0.0, 0.0, -0.612, 0.0),
    (0.0, 0.0, -0.5723, 0.0),
    (0.0, 0.163941, 0.0, PI / 2),
    (0.0, 0.1157, 0.0, -PI / 2),
    (0.0, 0.0922, 0.0, 0.0),
]

SAWYER_DH = [
    (0.0, 0.317, 0.081, -PI / 2),
    (PI / 2, 0.1925, 0.0, PI / 2),
    (0.0, 0.400, 0.0, -PI / 2),
    (0.0, -0.1685, 0.0, PI / 2),
    (0.0, 0.400, 0.0, -PI / 2),
    (PI, 0.1363, 0.0, -PI / 2),
    (-0.17453 + PI / 2, 0.1345, 0.0, 0.0),
]

#: URDF joint origins (xyz, rpy) of right_j0..right_j6, then the fixed right_hand frame.
SAWYER_URDF = [
    ((0.0, 0.0, 0.08), (0.0, 0.0, 0.0)),
    ((0.081, 0.05, 0.237), (-PI / 2, PI / 2, 0.0)),
    ((0.0, -0.14, 0.1425), (PI / 2, 0.0, 0.0)),
    ((0.0, -0.042, 0.26), (-PI / 2, 0.0, 0.0)),
    ((0.0, -0.125, -0.1265), (PI / 2, 0.0, 0.0)),
    ((0.0, 0.031, 0.275), (-PI / 2, 0.0, 0.0)),
    ((0.0, -0.11, 0.1053), (-PI / 2, -0.17453, 3.1416)),
]
SAWYER_HAND = ((0.0, 0.0, 0.0245), (0.0, 0.0, 1.570796))

UR10_LIMITS = {  # joint: (lower, upper, velocity)
    "shoulder_pan_joint": (-2 * PI, 2 * PI, 2.0944),
    "shoulder_lift_joint": (-2 * PI, 2 * PI, 2.0944),
    "elbow_joint": (-PI, PI, 3.1416),
    "wrist_1_joint": (-2 * PI, 2 * PI, 3.1416),
    "wrist_2_joint": (-2 * PI, 2 * PI, 3.1416),
    "wrist_3_joint": (-2 * PI, 2 * PI, 3.1416),
}
SAWYER_LIMITS = {
    "right_j0": (-3.0503, 3.0503, 1.74),
    "right_j1": (-3.8095, 2.2736, 1.328),
    "right_j2": (-3.0426, 3.0426, 1.957),
    "right_j3": (-3.0439, 3.0439, 1.957),
    "right_j4": (-2.9761, 2.9761, 3.485),
    "right_j5": (-2.9761, 2.9761, 3.485),
    "right_j6": (-4.7124, 4.7124, 4.545),
}


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH: Rot_z(theta) Trans_z(d) Trans_x(a) Rot_x(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def dh_chain(q: np.ndarray, table: list) -> np.ndarray:
    """Base-to-tool transform of a DH table at joint vector q."""
    T = np.eye(4)
    for qi, (offset, d, a, alpha) in zip(q, table, strict=True):
        T = T @ dh_transform(qi + offset, d, a, alpha)
    return T


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _origin(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = _rpy(*rpy)
    T[:3, 3] = xyz
    return T


def sawyer_urdf_chain(q: np.ndarray) -> np.ndarray:
    """right_arm_base_link -> right_hand from the URDF joint origins (revolute about z)."""
    T = np.eye(4)
    for qi, (xyz, rpy) in zip(q, SAWYER_URDF, strict=True):
        Rz = np.eye(4)
        Rz[:2, :2] = [[np.cos(qi), -np.sin(qi)], [np.sin(qi), np.cos(qi)]]
        T = T @ _origin(xyz, rpy) @ Rz
    return T @ _origin(*SAWYER_HAND)
