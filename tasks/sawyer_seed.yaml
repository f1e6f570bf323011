# The seed assignment on the 7-joint Sawyer: pseudoinverse with the manipulability
# gradient in the nullspace (Eq. 6, 9, 10).
name: sawyer_seed
description: "Seed path on the Sawyer, quaternion error, J^+ with manipulability nullspace"
robot:
  model: sawyer
reference:
  type: seed
  zoffset: 0.0               # the Sawyer's base is the world origin
law:
  name: quaternion
  gain: 10.0                 # K_p = K_o [1/s]
resolver:
  name: pinv
  nullspace:
    objective: manipulability
    gain: 50.0               # eta of Eq. 10
start:
  ik_guess: [-0.61, -0.06, -0.67, 1.49, -1.77, -0.68, 2.92]
