"""JSON that every writer of qpik shares (files, the service's wire): a module with no
imports beyond the standard library, so a client that only talks to a service stays light."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["json_safe"]


def json_safe(value: Any) -> Any:
    """Non-finite floats (e.g. cond at a singularity) as null, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
