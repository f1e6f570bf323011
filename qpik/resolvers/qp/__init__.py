"""What the QP form of the one controller needs: the joint box, the statuses, the record of
a QP against its closed form, and the solvers' backends (:mod:`.backends`)."""

from qpik.resolvers.qp.bounds import JointBox, QPLimits
from qpik.resolvers.qp.status import STATUS_NAMES, QPStatus

__all__ = ["STATUS_NAMES", "JointBox", "QPLimits", "QPStatus"]
