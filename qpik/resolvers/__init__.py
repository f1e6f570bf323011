"""The resolver forms of a task file's ``resolver.name``, and the QP's machinery.

Every form is the one controller's (:class:`~qpik.stack.StackResolver`; a ``law:`` task
file is a stack of one, :mod:`qpik.stack.one_task`): :data:`RESOLVERS` is their catalogue,
their equations and summaries. :mod:`qpik.resolvers.qp` holds what the QP
form needs: the joint box (:class:`QPLimits`), the solvers' backends and the statuses.
"""

from __future__ import annotations

from dataclasses import dataclass

from qpik.resolvers.qp import STATUS_NAMES, QPLimits, QPStatus
from qpik.resolvers.qp.backends import available_solvers, check_solver

__all__ = [
    "RESOLVERS",
    "STATUS_NAMES",
    "QPLimits",
    "QPStatus",
    "ResolverForm",
    "available_solvers",
    "check_solver",
]


@dataclass(frozen=True)
class ResolverForm:
    """One ``resolver.name``: the seed's equations it is and a line on it (the fields of
    ``resolver:`` each takes: :attr:`qpik.config.control.ResolverConfig.FIELDS`)."""

    name: str
    equations: str
    summary: str


#: The forms by ``resolver.name``.
RESOLVERS: dict[str, ResolverForm] = {
    f.name: f
    for f in (
        ResolverForm("inverse", "Eq. 4, 23, 26", "exact inverse J^-1 (square Jacobian only)"),
        ResolverForm(
            "pinv", "Eq. 6-11", "Moore-Penrose pseudoinverse J^+, optional nullspace objective"
        ),
        ResolverForm("dls", "Eq. 12-15", "damped least squares (J^T J + lambda^2 I)^-1 J^T"),
        ResolverForm(
            "qp",
            "Eq. 6-15 as QPs",
            "velocity QP with hard joint bounds (daqp, osqp, proxqp, ...; mink)",
        ),
    )
}
