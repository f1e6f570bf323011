# A Franka Research 3 (robots/fr3.xml, hand TCP) tracing a closed 10 cm square in a
# horizontal plane in front of it, the hand pointing down, with the QP resolver inside the
# joint position, velocity and acceleration limits, at libfranka's 1 kHz. Runs in
# simulation as is; on an arm, or franky-sim (add --robot-realtime ignore):
#   qpik run fr3_square --plant franka --robot-address HOST
# On a real arm the plant caps the acceleration at 2.45 rad/s^2 (robot.lost_command:
# extrapolate, docs/franka.md), under the 5.7 rad/s^2 these 0.6 s sides ask of joint 4:
# give the sides 0.9 s there.
name: fr3_square
description: "FR3 hand-down 10 cm square in 2.4 s, quintic profile, 1 kHz, QP with limits"
robot:
  model: fr3
reference:
  type: waypoints
  waypoints:
    - {position: [0.45, -0.05, 0.45], euler_zyx: [0.0, 0.0, 3.141592653589793]}
    - {position: [0.55, -0.05, 0.45]}
    - {position: [0.55, 0.05, 0.45]}
    - {position: [0.45, 0.05, 0.45]}
  closed: true
  durations: [0.6, 0.6, 0.6, 0.6]   # [s]
  profile: quintic
  dt: 0.001                          # [s] libfranka's period
law: {name: quaternion, gain: 10.0}   # [1/s]
resolver:
  name: qp
  damping: 0.001
  limits: {position: true, velocity: true, acceleration: 8.0}   # [rad/s^2]
start:
  ik_guess: [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]   # franky-sim's and the arm's usual home
