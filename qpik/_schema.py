"""The strict pydantic base of every validated input (task files, physics parameters,
service messages): unknown keys, NaN and inf are refused; errors name the field."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError

__all__ = ["NonNegativeFloat", "PositiveFloat", "StrictModel", "Vec3", "Vec4", "format_errors"]

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[float], Field(min_length=4, max_length=4)]


class StrictModel(BaseModel):
    """Forbids unknown fields and non-finite numbers; validates assignments too."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, validate_assignment=True)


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
