# tasks/ur10_seed_qp.yaml with the path kept when the limits bind: the QP scales the
# feedforward by alpha in [0, 1] (as large as the joint limits allow, the direction
# kept) and the reference's clock advances by alpha a step. On edge c1 -> c2 the arm
# slows down along the path instead of leaving it by 109 mm; the summary's timing block
# says what that costs.
name: ur10_seed_scaled_qp
description: "Seed path on the UR10, QP with direction scaling and adaptive timing"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0, timing: adaptive}
law: {name: quaternion, gain: 10.0}
resolver:
  name: qp
  solver: daqp
  limits: {position: true, velocity: true}
  scaling: direction
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
