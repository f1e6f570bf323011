"""The plant interface: what the stepper drives, a simulated or a real arm.

Each control step the stepper asks the plant for a measurement, hands the command of
that measurement back, and the plant advances by one control period. A plant is the only
place that knows how the arm moves: :class:`~qpik.run.kinematic.KinematicPlant`
integrates ``q += q_dot dt``, :class:`~qpik.run.physics.PhysicsPlant` runs MuJoCo's
dynamics under velocity servos; a remote robot is a plant whose measurements arrive
over the network.
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

__all__ = ["Measurement", "Plant"]


class Measurement(NamedTuple):
    """What a plant reports at the start of a control step.

    Attributes:
        q: Joint positions the controller sees [rad] (with the plant's measurement noise).
        qvel: Joint velocities [rad/s] (measured, or the last command where the plant
            has no other).
        q_true: The joint positions to record [rad] (the simulation's true state; ``q``
            itself where the plant measures exactly).
    """

    q: np.ndarray
    qvel: np.ndarray
    q_true: np.ndarray


@runtime_checkable
class Plant(Protocol):
    """A robot arm driven by joint velocity commands, one control period at a time."""

    #: Control period [s].
    dt: float
    #: Whether ``Measurement.q`` is the true state (no noise), so the stepper can record
    #: the robot as the controller left it.
    exact: bool
    # Optional: ``realtime = True`` on a plant whose arm moves in real time whatever the
    # loop does (a remote or real robot): a step after skipped deadlines then spans more
    # than one period, and a streamed twist moves over all of it (absent: False).

    def measure(self) -> Measurement:
        """The state at the start of this control step."""
        ...

    def apply(self, qd: np.ndarray, k: int) -> None:
        """Command ``qd`` [rad/s] for control step ``k`` and advance one period."""
        ...

    def final_q(self) -> np.ndarray:
        """The true joint positions after the last step [rad] (a copy)."""
        ...

    def record(self) -> Any:
        """What the plant measured besides the joints (a physics record), or None."""
        ...
