"""The pieces every part of the schema shares: limits on a run's size, the strict
base model, and an orientation given one of three ways."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from qpik._schema import (
    Angle,
    PositiveFloat,
    StrictModel,
    Vec4,
)

PositiveVec3 = Annotated[list[PositiveFloat], Field(min_length=3, max_length=3)]

#: At most this many control steps in a run (1000 s at 1 kHz): its per-step record is
#: allocated before the run.
MAX_STEPS = 1_000_000
#: A task file larger than this is refused before it is parsed.
MAX_TASK_BYTES = 1_000_000

_Strict = StrictModel


class _Orientation(_Strict):
    """An orientation: ``euler_zyx: [z, y, x]`` [rad] (MATLAB eul2quat order) or
    ``quat: [w, x, y, z]`` (normalised on use)."""

    euler_zyx: Annotated[list[Angle], Field(min_length=3, max_length=3)] | None = None
    """[rad] ZYX Euler angles given as [z, y, x], as the seed's eul2quat reads them."""
    quat: Vec4 | None = None
    """Unit quaternion [w, x, y, z] (normalised on use; not zero)."""

    @model_validator(mode="after")
    def _one_orientation(self) -> _Orientation:
        if self.euler_zyx is not None and self.quat is not None:
            raise ValueError("give either euler_zyx or quat, not both")
        if self.quat is not None and math.sqrt(sum(c * c for c in self.quat)) < 1e-9:
            raise ValueError("quat must not be zero")
        return self
