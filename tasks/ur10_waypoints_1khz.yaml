# A general waypoint path at a 1 kHz control rate: a tool-down square in front of the
# UR10, quintic (minimum-jerk) timing, orientations slerped between waypoints.
name: ur10_waypoints_1khz
description: "Tool-down square, quintic profile, 1 kHz, quaternion law"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference:
  type: waypoints
  waypoints:
    - {position: [0.5, -0.2, 1.1], euler_zyx: [0.0, 3.141592653589793, 0.0]}
    - {position: [0.7, -0.2, 1.1]}
    - {position: [0.7, 0.2, 1.2], euler_zyx: [0.5, 3.141592653589793, 0.0]}
    - {position: [0.5, 0.2, 1.1]}
  closed: true
  durations: [1.0, 1.5, 1.0, 1.5]   # [s]
  profile: quintic
  dt: 0.001                          # [s] control step
law: {name: quaternion, gain: 20.0}
resolver: {name: inverse}
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
