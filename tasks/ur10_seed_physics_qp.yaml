# The seed path in MuJoCo at 1 kHz: velocity servos, gravity, joint friction. On edge
# c1 -> c2 the closed form asks more than the servos can give (try --resolver inverse:
# the arm leaves the path by most of a metre); the QP holds every joint to its velocity
# limit, so the arm slows down predictably on that edge and returns to the path.
name: ur10_seed_physics_qp
description: "Seed path in MuJoCo at 1 kHz, QP with velocity limits against the servos' range"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0, substeps: 49}   # dt = 8/164/49 = 0.996 ms
law: {name: quaternion, gain: 10.0}
resolver: {name: qp, solver: daqp}
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
simulation:
  type: physics
  timestep: 0.0009955201592832255   # one physics step per control step
  frictionloss: 1.0
  gravity: true
