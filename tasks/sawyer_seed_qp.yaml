# The Sawyer seed task as a QP: strict priority reproduces Eq. 6 (J^+ v plus the
# manipulability gradient in the nullspace) wherever no limit binds.
name: sawyer_seed_qp
description: "Seed path on the Sawyer, strict-priority QP twin of Eq. 6 with hard joint limits"
robot:
  model: sawyer
reference: {type: seed, zoffset: 0.0}
law: {name: quaternion, gain: 10.0}
resolver:
  name: qp
  solver: daqp
  priority: strict
  nullspace: {objective: manipulability, gain: 50.0}
  limits: {position: true, velocity: true}
start:
  ik_guess: [-0.61, -0.06, -0.67, 1.49, -1.77, -0.68, 2.92]
