# Geometric Jacobian, angle-axis error and L matrix (Eq. 16-23)
name: ur10_angle_axis
description: "Geometric Jacobian, angle-axis error and L matrix (Eq. 16-23)"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law:
  name: angle_axis
  gain: 10.0
resolver:
  name: inverse
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
