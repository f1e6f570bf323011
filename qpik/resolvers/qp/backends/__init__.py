"""QP solver backends: one uniform call, solvers picked by name."""

from qpik.resolvers.qp.backends.registry import *  # noqa: F403
from qpik.resolvers.qp.backends.registry import __all__  # noqa: F401
