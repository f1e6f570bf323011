"""Every law as a velocity QP with hard joint bounds, solved each control step."""

from qpik.resolvers.qp.resolver import STATUS_NAMES, QPLimits, QPResolver, QPStatus, check_solver

__all__ = ["STATUS_NAMES", "QPLimits", "QPResolver", "QPStatus", "check_solver"]
