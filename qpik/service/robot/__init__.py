"""Robots the service reaches over a link: ``remote`` the plant of a robot on the network
and ``bridge`` its Zenoh process, ``sim`` such a robot in MuJoCo (``qpik robot-sim``),
``gripper`` a Franka hand's child process."""
