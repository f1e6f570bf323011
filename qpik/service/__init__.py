"""The controller service: the stepper run online (``qpik serve``), driven over Zenoh.

``api`` the request and state messages, ``spec`` the service file, ``driver`` the modes
the loop commands, ``server`` the loop, its threads and the request handlers,
``transport`` Zenoh sessions and keys, ``client`` the Python client, ``remote`` a robot
on the network (and ``robot_sim``, one in MuJoCo), ``recording`` the chunked record.
"""

from qpik.service.client import Client, GoalFailed, RequestError
from qpik.service.transport import ServiceUnavailable, TransportError

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable", "TransportError"]
