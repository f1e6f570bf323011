# Damped least squares (Eq. 12-15) on the seed path: lower joint speeds near the
# singular stretch of edge c1 -> c2, at the price of a larger tracking error.
name: ur10_dls
description: "Seed path on the UR10, quaternion error, damped least squares (Eq. 15)"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law: {name: quaternion, gain: 10.0}
resolver:
  name: dls
  damping: 0.05              # lambda
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
