# The seed path near its singular stretch (edge c1 -> c2) as a QP: the closed form
# (tasks/ur10_seed.yaml) commands up to 7.2 rad/s there, beyond the UR10's 2.1 to 3.1
# rad/s; the QP holds every joint to its velocity limit and lags the path instead.
name: ur10_seed_qp
description: "Seed path on the UR10, quaternion law, QP twin of J^-1 with hard joint limits"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law: {name: quaternion, gain: 10.0}
resolver:
  name: qp
  solver: daqp
  limits: {position: true, velocity: true}
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
