# Physics in the loop: the tool-down square at 1 kHz with the UR10 in MuJoCo under joint
# velocity servos, gravity, a 2 kg payload, joint friction, 0.5 mrad of measurement noise,
# one control step of command latency and a 40 N push at t = 2 s. The closed loop holds
# the path; `qpik run ur10_physics_qp --law open_loop` shows the open loop sagging away.
name: ur10_physics_qp
description: "UR10 in MuJoCo under velocity servos and disturbances, quaternion law, QP"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference:
  type: waypoints
  waypoints:
    - {position: [0.5, -0.2, 1.1], euler_zyx: [0.0, 3.141592653589793, 0.0]}
    - {position: [0.7, -0.2, 1.1]}
    - {position: [0.7, 0.2, 1.2], euler_zyx: [0.5, 3.141592653589793, 0.0]}
    - {position: [0.5, 0.2, 1.1]}
  closed: true
  durations: [1.0, 1.5, 1.0, 1.5]
  profile: quintic
  dt: 0.001
law: {name: quaternion, gain: 20.0}
resolver: {name: qp, solver: daqp}
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
simulation:
  type: physics
  timestep: 0.001        # [s]
  kv: 200.0              # [N m s/rad] velocity servo gain
  damping: 0.5           # [N m s/rad]
  frictionloss: 1.0      # [N m]
  armature: 0.05         # [kg m^2]
  gravity: true
  payload: 2.0           # [kg] at tool0
  noise: 0.0005          # [rad]
  latency: 1             # [control steps]
  pulse: {force: [0.0, 40.0, 0.0], start: 2.0, duration: 0.1}
