# The seed path with the closed form J^-1 and runtime safety after it: commands over a
# joint's velocity limit are scaled as a whole (direction kept) and the arm slows near
# singularities (MoveIt Servo's thresholds). tasks/ur10_seed.yaml is the same run
# without it: 7 steps over the UR10's 2.1 to 3.1 rad/s limits.
name: ur10_seed_safety
description: "Seed path on the UR10, J^-1 with velocity scaling (direction kept) after the resolver"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference: {type: seed, zoffset: 1.0}
law: {name: quaternion, gain: 10.0}
resolver: {name: inverse}
start:
  ik_guess: [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
safety: {velocity: scale}
