# The seed assignment on the UR10: the closed four-corner path, quaternion law (Eq. 24-27),
# exact Jacobian inverse. The default task of `qpik run`.
name: ur10_seed
description: "Seed path on the UR10, quaternion error (Eq. 26), J^-1"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}   # the seed's zoffset: base 1 m above the ground
reference:
  type: seed
  zoffset: 1.0
  tfinal: 8.0                # [s]
  samples_per_segment: 41    # 164 samples, dt = 8/164 s as in the seed
law:
  name: quaternion
  gain: {position: 10.0, orientation: 10.0}   # K_p, K_o [1/s]
resolver:
  name: inverse
start:
  # IK of c1 from this guess. Of the UR10's eight IK branches at c1 this one (shoulder
  # left, elbow -2.21 rad) stays clear of the singularity and the elbow limit on the
  # edge c1 -> c2; the facts sheet's tool-down start (elbow +2.63) folds the elbow to
  # its pi limit there and the Jacobian inverse diverges at the seed's 20 Hz.
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
