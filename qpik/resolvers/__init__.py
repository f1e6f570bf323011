"""Resolvers: turn a law's task problem into joint velocities."""

from .base import Resolver
from .closed_form import DampedLeastSquares, InverseResolver, PseudoinverseResolver

__all__ = [
    "RESOLVERS",
    "DampedLeastSquares",
    "InverseResolver",
    "PseudoinverseResolver",
    "Resolver",
]

#: Resolvers by config name.
RESOLVERS: dict[str, type[Resolver]] = {
    r.name: r for r in (InverseResolver, PseudoinverseResolver, DampedLeastSquares)
}
