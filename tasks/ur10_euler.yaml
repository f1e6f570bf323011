# Analytical Jacobian, ZYX Euler-angle error (Eq. 3-5), through the seed's gimbal-lock corners
name: ur10_euler
description: "Analytical Jacobian, ZYX Euler-angle error (Eq. 3-5), through the seed's gimbal-lock corners"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law:
  name: euler
  gain: 10.0
resolver:
  name: inverse
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
