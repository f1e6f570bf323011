# A tool-down line in front of the UR10 that runs through a sphere: the QP keeps every
# link at least 20 mm from it (one velocity-damper row per link within 0.1 m) and slides
# the tool over it, then back onto the line. tasks/ur10_obstacle.yaml is the closed form
# on the same scene; `qpik run ur10_obstacle --no-safety` goes through the sphere.
name: ur10_obstacle_qp
description: "Tool-down line through a sphere: the QP slides over it at >= 20 mm"
robot:
  model: ur10
  base: {position: [0.0, 0.0, 1.0]}
reference:
  type: waypoints
  waypoints:
    - {position: [0.6, -0.3, 1.2], euler_zyx: [0.0, 3.141592653589793, 0.0]}
    - {position: [0.6, 0.3, 1.2]}
  durations: [3.0]   # [s]
  profile: quintic
  dt: 0.002          # [s] control step
law: {name: quaternion, gain: 10.0}
resolver: {name: qp, solver: daqp}
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
collision:
  obstacles:
    - {name: ball, type: sphere, size: [0.06], position: [0.6, 0.0, 1.17]}
  pairs: [[robot, obstacles]]
  minimum_distance: 0.02     # [m] d_min
  detection_distance: 0.1    # [m]
