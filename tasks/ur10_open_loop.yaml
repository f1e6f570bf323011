# Open-loop resolved rate (Eq. 2): no feedback, the error drifts
name: ur10_open_loop
description: "Open-loop resolved rate (Eq. 2): no feedback, the error drifts"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law:
  name: open_loop
  gain: 10.0
resolver:
  name: inverse
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
