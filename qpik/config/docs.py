"""The schema's field table, as the README prints it (``qpik schema --markdown``)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel

from qpik.config.task import (
    TaskConfig,
)


def _submodels(annotation: Any) -> list[tuple[type[BaseModel], str]]:
    """The models inside a field's type (with ``[]`` for those in a list)."""
    import typing

    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [(annotation, "")]
    out = []
    origin = typing.get_origin(annotation)
    for arg in typing.get_args(annotation):
        for model, suffix in _submodels(arg):
            out.append((model, "[]" + suffix if origin is list else suffix))
    return out


def _type_text(annotation: Any) -> str:
    import types
    import typing

    origin = typing.get_origin(annotation)
    if origin is Literal:
        return " \\| ".join(str(a) for a in typing.get_args(annotation))
    if origin is Annotated:
        return _type_text(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        parts = [_type_text(a) for a in typing.get_args(annotation) if a is not type(None)]
        return " or ".join(dict.fromkeys(parts))
    if origin is list:
        return f"list of {_type_text(typing.get_args(annotation)[0])}"
    if origin is dict:
        return "mapping"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "mapping"
    return {float: "number", int: "integer", bool: "true/false", str: "text"}.get(
        annotation, str(annotation)
    )


def field_rows(model: type[BaseModel] = TaskConfig, prefix: str = "") -> list[tuple[str, ...]]:
    """(field path, type, default, description) of every field of a task, depth first;
    the same descriptions the JSON schema carries."""
    rows: list[tuple[str, ...]] = []
    for name, info in model.model_fields.items():
        path = f"{prefix}{name}"
        default = (
            "required" if info.is_required() else repr(info.get_default(call_default_factory=True))
        )
        if isinstance(info.get_default(call_default_factory=True), BaseModel):
            default = "(see below)"
        rows.append((path, _type_text(info.annotation), default, info.description or ""))
        seen = set()
        for sub, suffix in _submodels(info.annotation):
            if sub in seen:
                continue
            seen.add(sub)
            rows += field_rows(sub, f"{path}{suffix}.")
    return rows


def fields_markdown(model: type[BaseModel] = TaskConfig, prefix: str = "") -> str:
    """Every field of ``model`` (default: a task) as a Markdown table (``qpik schema
    --markdown``; the README's field reference is this table)."""
    lines = ["| field | type | default | what |", "|---|---|---|---|"]
    for path, kind, default, text in field_rows(model, prefix):
        cells = [f"`{path}`", kind, f"`{default}`", text]
        lines.append("| " + " | ".join(c.replace("\n", " ") for c in cells) + " |")
    return "\n".join(lines)
