"""The loop process (``python -m qpik.service.loop``): ``process`` the loop itself (the
stepper, the plant, deadlines, requests at step boundaries), ``driver`` the modes it
commands, ``_kernels`` the driver's compiled pieces."""
