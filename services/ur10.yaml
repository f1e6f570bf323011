# The default service of `qpik serve`: the UR10 in MuJoCo (velocity servos, gravity) at
# 1 kHz, quaternion law (Eq. 24-27), QP resolver (DAQP) with position, velocity and
# acceleration limits, holding its start pose (tool down at [0.5, -0.2, 1.1] m) until a
# client sends a request.
name: ur10_service
description: "UR10 controller service: MuJoCo physics at 1 kHz, quaternion law, QP"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
law: {name: quaternion, gain: 20.0}
resolver:
  name: qp
  solver: daqp
  limits: {position: true, velocity: true, acceleration: 10.0}   # [rad/s^2]
start:
  q: [2.451745, -1.294562, 2.451129, -2.727363, -1.570796, 0.880949]   # [rad]
simulation:
  type: physics
  timestep: 0.001        # [s]
  kv: 200.0              # [N m s/rad] velocity servo gain
  damping: 0.5           # [N m s/rad]
  gravity: true
  gravity_compensation: true   # the servos hold the arm against gravity
service:
  name: arm
  rate: 1000.0           # [Hz]
  telemetry_hz: 100.0    # [Hz]
  twist_timeout: 0.1     # [s] MoveIt Servo's incoming_command_timeout
  listen: ["tcp/127.0.0.1:7447"]
