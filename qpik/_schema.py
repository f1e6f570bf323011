"""The strict pydantic base of every validated input (task files, physics parameters,
service messages): unknown keys, NaN and inf, strings for numbers and numbers out of a
physically meaningful range are refused; errors name the field. Each field's docstring
is its description in the JSON schema (``qpik schema``), units in brackets."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

__all__ = [
    "Angle",
    "Coordinate",
    "Duration",
    "JointVector",
    "NonNegativeFloat",
    "PositiveFloat",
    "StrictModel",
    "Vec3",
    "Vec4",
    "format_errors",
]

#: Largest magnitude of any number in a config: past it a value is a typo, and squares of
#: it (gains, dampings) would overflow into inf or NaN.
LARGE = 1e6

PositiveFloat = Annotated[float, Field(gt=0, le=LARGE)]
NonNegativeFloat = Annotated[float, Field(ge=0, le=LARGE)]
Coordinate = Annotated[float, Field(ge=-1e3, le=1e3)]  # [m]
Angle = Annotated[float, Field(ge=-100.0, le=100.0)]  # [rad]
Duration = Annotated[float, Field(ge=1e-3, le=1e5)]  # [s]
Vec3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
Vec4 = Annotated[
    list[Annotated[float, Field(ge=-LARGE, le=LARGE)]], Field(min_length=4, max_length=4)
]
JointVector = Annotated[list[Angle], Field(min_length=1, max_length=1000)]  # [rad]


class StrictModel(BaseModel):
    """Forbids unknown fields, non-finite numbers and strings where numbers belong;
    validates assignments too; field docstrings are the schema's descriptions."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        validate_assignment=True,
        strict=True,
        use_attribute_docstrings=True,
    )


def _clean_loc(loc: tuple, prefix: str = "") -> str:
    parts = [prefix, *loc] if prefix else list(loc)
    # The discriminated reference union puts its tag after "reference".
    if len(parts) > 1 and parts[0] == "reference" and parts[1] in ("seed", "waypoints"):
        del parts[1]
    # Other unions (number | list | model) put the member's type name in the path.
    keep = [
        str(p) for p in parts if not (isinstance(p, str) and (p[:1].isupper() or p in _TYPE_TAGS))
    ]
    return ".".join(keep) or "task"


_TYPE_TAGS = {"float", "int", "str", "constrained-float", "list[float]", "list[constrained-float]"}
_MISMATCH = ("_type", "_parsing")


def format_errors(exc: ValidationError, prefix: str = "") -> str:
    """One line naming each offending field; of a union's alternatives, the one that
    fits the input's shape."""
    errors = [(_clean_loc(e["loc"], prefix), e) for e in exc.errors()]
    messages: list[str] = []
    for loc, err in errors:
        if err["type"].endswith(_MISMATCH):
            # A union member of the wrong shape: skip it when another member says more.
            others = [
                e
                for other, e in errors
                if e is not err
                and (other == loc or other.startswith(loc + "."))
                and not e["type"].endswith(_MISMATCH)
            ]
            if others:
                continue
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "extra_forbidden":
            msg = "unknown field"
        elif err["type"] == "missing":
            msg = "missing field"
        line = f"{loc}: {msg}"
        if line not in messages:
            messages.append(line)
    extra = f" (and {len(messages) - 3} more)" if len(messages) > 3 else ""
    return "; ".join(messages[:3]) + extra
