"""What crosses a boundary between the service's processes or to its clients: ``api`` the
requests and states (pydantic), ``messages`` the typed messages between the service and
its loop process, ``transport`` Zenoh sessions, keys and the robot wire format, ``ring``
the shared step ring, ``client`` the Python client, ``docs`` the generated reference.
Nothing here loads the controller (numba, MuJoCo)."""
