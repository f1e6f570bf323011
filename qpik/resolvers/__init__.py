"""Resolvers: turn a law's task problem into joint velocities (closed form or QP).

To add a resolver: a :class:`Resolver` subclass in its own module, taking
``(robot, dt, m, **options)`` with the config fields it names in ``options``, and one
entry in :data:`RESOLVERS`.
"""

from qpik.resolvers.base import Resolver
from qpik.resolvers.closed_form import DampedLeastSquares, InverseResolver, PseudoinverseResolver
from qpik.resolvers.qp import STATUS_NAMES, QPLimits, QPResolver, QPStatus
from qpik.resolvers.qp.backends import available_solvers, check_solver

__all__ = [
    "RESOLVERS",
    "STATUS_NAMES",
    "DampedLeastSquares",
    "InverseResolver",
    "PseudoinverseResolver",
    "QPLimits",
    "QPResolver",
    "QPStatus",
    "Resolver",
    "available_solvers",
    "check_solver",
]

#: Resolvers by config name.
RESOLVERS: dict[str, type[Resolver]] = {
    r.name: r for r in (InverseResolver, PseudoinverseResolver, DampedLeastSquares, QPResolver)
}
