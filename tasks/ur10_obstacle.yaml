# The scene of tasks/ur10_obstacle_qp.yaml with the closed form J^+: the safety filter
# slows the command inside the detection distance, in proportion to the gap left above
# d_min, and the arm comes to rest 20 mm from the sphere (it cannot go around it: the
# closed form knows nothing of the obstacle). With --no-safety it goes through it.
name: ur10_obstacle
description: "The same line and sphere with J^+ and the safety filter: slows down and stops at 20 mm"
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
resolver: {name: pinv}
safety: {collision: true}
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
collision:
  obstacles:
    - {name: ball, type: sphere, size: [0.06], position: [0.6, 0.0, 1.17]}
  pairs: [[robot, obstacles]]
  minimum_distance: 0.02     # [m] d_min
  detection_distance: 0.1    # [m]
