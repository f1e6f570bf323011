"""The controller service: the stepper run online (``qpik serve``), driven over Zenoh.

One sub-package per process, and what crosses between them:

* ``server``: the service process (Zenoh, the request checks, the states, the record);
* ``loop``: the loop process (the stepper, the plant, the driver's modes);
* ``robot``: a robot on the network (its plant, its bridge process, ``qpik robot-sim``)
  and a Franka's hand;
* ``wire``: the requests and states, the messages between the processes, the step ring,
  Zenoh, the Python client;
* ``spec``: the service file, which both processes read.
"""

from qpik.service.wire.client import Client, GoalFailed, RequestError
from qpik.service.wire.transport import ServiceUnavailable, TransportError

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable", "TransportError"]
