"""The controller service: the stepper run online (``qpik serve``), driven over Zenoh.

``api`` the request and state messages, ``spec`` the service file, ``driver`` the modes
the loop commands, ``loop`` the loop process, ``server`` the service process (Zenoh, the
request checks), ``ring`` and ``publisher`` the shared step ring and the states formatted
from it, ``recording`` the chunked record, ``live`` the live Rerun stream, ``transport``
Zenoh sessions and keys, ``client`` the Python client, ``remote`` a robot on the network
(and ``robot_sim``, one in MuJoCo), ``docs`` the generated reference.
"""

from qpik.service.client import Client, GoalFailed, RequestError
from qpik.service.transport import ServiceUnavailable, TransportError

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable", "TransportError"]
