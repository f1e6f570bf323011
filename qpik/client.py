"""``from qpik.client import Client``: the Python client of a running service (see
:mod:`qpik.service.wire.client`)."""

from qpik.service.wire.client import Client, GoalFailed, RequestError
from qpik.service.wire.transport import ServiceUnavailable, TransportError

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable", "TransportError"]
