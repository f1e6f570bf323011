"""Position-level IK for the start configuration: reach the first reference pose."""

from __future__ import annotations

import numpy as np

from qpik.errors import StartError
from qpik.model.robot import Robot
from qpik.model.rotations import quat_error

__all__ = ["check_start", "solve_pose", "unreachable_waypoints"]


def solve_pose(
    robot: Robot,
    position: np.ndarray,
    quat: np.ndarray,
    guess: np.ndarray,
    tol: float = 1e-10,
    max_iter: int = 500,
) -> np.ndarray:
    """Joint vector placing the end effector at a pose, by damped Newton steps from a guess.

    The guess picks the arm's IK branch (elbow up or down, wrist flip). Each iteration
    solves ``(J J^T + mu^2 I) y = e``, ``q += J^T y`` with ``e = [p - p(q); 2 e_o]``
    (Eq. 25), ``mu`` shrinking as the error does.

    Raises:
        StartError: No convergence (the pose is likely out of reach) or the solution lies
            outside the joint limits.
    """
    q = np.array(guess, dtype=float)
    err = np.inf
    for _ in range(max_iter):
        p, qe = robot.fk(q)
        e = np.concatenate([position - p, 2.0 * quat_error(quat, qe)])
        err = float(np.linalg.norm(e))
        if err < tol:
            break
        J = robot.jacobian()
        mu2 = min(1e-2, err**2)
        y = np.linalg.solve(J @ J.T + mu2 * np.eye(6), e)
        step = J.T @ y
        norm = np.linalg.norm(step)
        if norm > 0.5:  # [rad] keep Newton steps local
            step *= 0.5 / norm
        q += step
    else:
        raise StartError(
            f"start: IK from the guess did not reach the first reference pose (residual "
            f"{err:.3g}); the pose may be out of reach: give start.q or another start.ik_guess"
        )
    bad = robot.outside_limits(q, tol=1e-9)
    if bad:
        raise StartError(
            f"start: the IK solution from the guess has {bad}; give another start.ik_guess"
        )
    return q


def check_start(robot: Robot, q: np.ndarray, field: str = "start.q") -> np.ndarray:
    """``q`` if it lies inside the joint limits.

    Raises:
        StartError: A joint outside its limits, with its value and the limits (and a hint
            where the values look like degrees).
    """
    bad = robot.outside_limits(q)
    if bad:
        hint = ""
        if np.abs(q).max() > 2 * np.pi and np.abs(np.radians(q)).max() <= np.pi * 2:
            hint = " (degrees? qpik takes radians)"
        raise StartError(f"{field}: {bad}{hint}")
    return q


def unreachable_waypoints(
    robot: Robot, positions: np.ndarray, quats: np.ndarray, times: np.ndarray, q0: np.ndarray
) -> list[dict]:
    """The waypoints no joint configuration inside the limits reaches, each with the
    stretch of the reference around it (from the previous waypoint to the next).

    Each waypoint is solved by :func:`solve_pose` from the previous one's solution (from
    ``q0`` for the first), so the check follows the arm's branch along the path; a pose
    that fails is retried from ``q0`` and from the home pose before it counts as out of
    reach.
    """
    out = []
    q = np.array(q0, dtype=float)
    for i, (p, quat) in enumerate(zip(positions, quats, strict=True)):
        for guess in (q, q0, robot.q_home()):
            try:
                q = solve_pose(robot, p, quat, guess, tol=1e-8, max_iter=300)
                break
            except StartError:
                continue
        else:
            out.append(
                {
                    "index": i,
                    "position": [float(x) for x in p],
                    "t": float(times[i]),
                    "stretch": [
                        float(times[max(i - 1, 0)]),
                        float(times[min(i + 1, len(times) - 1)]),
                    ],
                }
            )
    return out
