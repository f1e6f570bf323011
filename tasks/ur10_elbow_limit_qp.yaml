# A path that drives a joint past its limit: the seed path from the tool-down start at c1
# (elbow +2.63 rad). On the edge c1 -> c2 the elbow folds toward its +-pi limit; the
# closed-form J^-1 (try --resolver inverse) carries it to 6 rad, crossing five joints'
# limits, and diverges. The QP (DAQP, position and velocity limits as hard bounds) keeps
# every joint inside and returns to the path.
name: ur10_elbow_limit_qp
description: "Seed path from the elbow-folding start: J^-1 crosses the limits, the QP does not"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law: {name: quaternion, gain: 10.0}
resolver:
  name: qp
  solver: daqp
  damping: 0.0               # the J^-1 twin
  limits: {position: true, velocity: true, margin: 0.0}
  on_failure: fallback
start:
  ik_guess: [1.66, -1.07, 2.63, -3.13, -1.57, 0.0]
