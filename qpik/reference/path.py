"""Piecewise paths through waypoints: straight lines in position, slerp in orientation.

A :class:`WaypointPath` is a continuous function of path time ``tau``; evaluating it at
any times gives poses and their consistent linear and angular velocities, so a control
rate finer than the trajectory's samples needs no ad-hoc interpolation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from qpik.model.rotations import Rotation  # scipy's, imported at its first use

__all__ = ["PathSamples", "WaypointPath"]

PathSamples = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


class WaypointPath:
    """Straight segments between waypoints, each timed by a velocity profile.

    On segment ``i`` (duration ``T_i``) with ``s = s(u)``, ``u = (tau - tau_i) / T_i``:

    * ``p = p_i + (p_{i+1} - p_i) s`` and ``p_dot = (p_{i+1} - p_i) ds/dt``;
    * ``Q = exp(s log(Q_{i+1} Q_i^-1)) Q_i`` (slerp along the shorter arc) and
      ``omega = theta_i r_i ds/dt``, with ``theta_i r_i`` the rotation vector of
      ``Q_{i+1} Q_i^-1`` (a fixed world axis per segment).

    Args:
        positions: Waypoint positions (M, 3) [m].
        quats: Waypoint orientations (M, 4), ``[w, x, y, z]``, unit.
        durations: Segment durations (M - 1,) [s]; for a single waypoint, one duration:
            the pose is then held for that long.
        profile: ``u -> (s, ds/du)``, see :mod:`qpik.reference.profiles`.
    """

    def __init__(
        self,
        positions: np.ndarray,
        quats: np.ndarray,
        durations: np.ndarray,
        profile: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
    ) -> None:
        self.positions = np.asarray(positions, dtype=float).reshape(-1, 3)
        quats = np.asarray(quats, dtype=float).reshape(-1, 4)
        self.quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
        self.durations = np.asarray(durations, dtype=float).reshape(-1)
        m = len(self.positions)
        if len(self.quats) != m:
            raise ValueError("positions and quats must have the same number of waypoints")
        if m == 1:
            # A held pose: one zero-length "segment" from the waypoint to itself.
            self.positions = np.vstack([self.positions, self.positions])
            self.quats = np.vstack([self.quats, self.quats])
        if len(self.durations) != len(self.positions) - 1:
            raise ValueError(f"need {len(self.positions) - 1} segment durations")
        self.profile = profile
        self.starts = np.concatenate([[0.0], np.cumsum(self.durations)])
        self.duration = float(self.starts[-1])
        # Rotation vector of each segment's relative rotation (shorter arc).
        self._rot = Rotation.from_quat(self.quats, scalar_first=True)
        self.rotvecs = (self._rot[1:] * self._rot[:-1].inv()).as_rotvec()

    def evaluate(self, tau: np.ndarray) -> PathSamples:
        """Pose and velocity at path times ``tau`` [s] (clipped to [0, duration]).

        Returns:
            (positions (N, 3), quats (N, 4), linear velocities (N, 3), angular
            velocities (N, 3)), all world frame, SI.
        """
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.duration)
        seg = np.clip(
            np.searchsorted(self.starts, tau, side="right") - 1, 0, len(self.durations) - 1
        )
        u = (tau - self.starts[seg]) / self.durations[seg]
        s, ds_du = self.profile(np.clip(u, 0.0, 1.0))
        sdot = ds_du / self.durations[seg]
        delta = self.positions[seg + 1] - self.positions[seg]
        p = self.positions[seg] + delta * s[:, None]
        v = delta * sdot[:, None]
        rv = self.rotvecs[seg]
        # Slerp: exp(s log(Q_{i+1} Q_i^-1)) Q_i, as scipy's rotation-vector composition.
        q = (Rotation.from_rotvec(rv * s[:, None]) * self._rot[seg]).as_quat(scalar_first=True)
        w = rv * sdot[:, None]
        return p, q, v, w
