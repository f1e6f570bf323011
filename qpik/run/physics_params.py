"""The ``simulation:`` block's physics fields: a schema with no simulator behind it (the
task file's validation reads it without loading MuJoCo; :mod:`qpik.run.physics` runs it)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError

from qpik._schema import Duration, NonNegativeFloat, PositiveFloat, StrictModel, format_errors
from qpik.errors import ConfigError

__all__ = ["PhysicsParams", "Pulse"]


class Pulse(StrictModel):
    """An external force on the tool's body for a while."""

    force: Annotated[
        list[Annotated[float, Field(ge=-1e5, le=1e5)]], Field(min_length=3, max_length=3)
    ]
    """[N] world frame."""
    start: Annotated[float, Field(ge=0, le=1e5)] = 0.0
    """[s] when the push begins."""
    duration: Duration = 0.1
    """[s] how long it lasts."""


class PhysicsParams(StrictModel):
    """The simulated arm and its disturbances (SI units); the ``simulation:`` block of a
    task file is this model plus the run's type and script.

    Raises:
        ConfigError: A field out of range, naming it (``simulation.damping``).
    """

    timestep: Annotated[float, Field(ge=1e-6, le=0.1)] = 0.001
    """[s] physics step (the largest that divides the control step is used)."""
    kv: PositiveFloat | list[PositiveFloat] = 200.0
    """[N m s/rad] velocity servo gain, one value or one per joint."""
    damping: NonNegativeFloat = 0.5
    """[N m s/rad] joint viscous damping."""
    frictionloss: NonNegativeFloat = 0.0
    """[N m] joint dry friction (a disturbance the feedback must beat)."""
    armature: Annotated[float, Field(ge=0, le=1e3)] = 0.05
    """[kg m^2] rotor inertia reflected at each joint."""
    gravity: bool = True
    """9.81 m/s^2 down, or off."""
    gravity_compensation: bool = False
    """The servos add the joint torques that hold the arm against gravity (as a real arm's velocity interface does)."""
    payload: Annotated[float, Field(ge=0, le=1e3)] = 0.0
    """[kg] mass at the tool site."""
    noise: Annotated[float, Field(ge=0, le=1.0)] = 0.0
    """[rad] standard deviation of the joint position measurement noise."""
    latency: Annotated[int, Field(ge=0, le=10_000)] = 0
    """[control steps] delay from a command to the servos."""
    pulse: Pulse | None = None
    """An external force pulse on the tool."""
    seed: Annotated[int, Field(ge=0, le=2**32 - 1)] = 0
    """Seed of the measurement noise."""

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise ConfigError(format_errors(exc, "simulation")) from None

    def servo_gains(self, n: int) -> np.ndarray:
        """kv per joint [N m s/rad].

        Raises:
            ConfigError: A list of gains whose length is not ``n``.
        """
        if isinstance(self.kv, list):
            if len(self.kv) != n:
                raise ConfigError(
                    f"simulation.kv: needs {n} values, one per joint, got {len(self.kv)}"
                )
            return np.asarray(self.kv, dtype=float)
        return np.full(n, float(self.kv))
