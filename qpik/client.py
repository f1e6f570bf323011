"""``from qpik.client import Client``: the Python client of a running service (see
:mod:`qpik.service.client`)."""

from qpik.service.client import Client, GoalFailed, RequestError
from qpik.service.transport import ServiceUnavailable, TransportError

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable", "TransportError"]
