"""Every law as a velocity QP with hard joint bounds, solved each control step."""

from qpik.resolvers.qp.bounds import JointBox, QPLimits
from qpik.resolvers.qp.record import QPRecord
from qpik.resolvers.qp.resolver import QPResolver
from qpik.resolvers.qp.status import STATUS_NAMES, QPStatus

__all__ = ["STATUS_NAMES", "JointBox", "QPLimits", "QPRecord", "QPResolver", "QPStatus"]
