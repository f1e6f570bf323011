# A camera on one arm watching the tool of the other, on two UR10s (robots/dual_ur10.xml):
# the left tool traces the tool-down square of dual_ur10_two_paths, and the right tool
# (a camera looking along its own z axis) keeps that axis pointed at the left tool, a
# look_at task (its rows: d(a_w - u)/dq with both frames moving) one level below the tool,
# so the camera's first turn (it starts 90 deg off) never moves the tool; a posture below
# both takes what is left.
name: dual_ur10_camera
description: "Two UR10s: the left tool on a square, the right tool's z axis kept on it"
robot:
  model: dual_ur10
  base: {position: [0.0, 0.0, 1.0]}
reference:
  type: waypoints
  waypoints:
    - {position: [0.5, 0.5, 1.1], euler_zyx: [0.0, 3.141592653589793, 0.0]}
    - {position: [0.7, 0.5, 1.1]}
    - {position: [0.7, 0.7, 1.1]}
    - {position: [0.5, 0.7, 1.1]}
  closed: true
  durations: [1.0, 1.0, 1.0, 1.0]   # [s]
  profile: quintic
  dt: 0.005                          # [s] control step
law: {name: quaternion, gain: 20.0}
resolver:
  name: qp
  solver: daqp
  damping: 0.001
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0, 2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
tasks:
  - {name: tool, type: frame, target: path}
  - {name: camera, type: look_at, frame: {site: right_tool0}, axis: [0, 0, 1], at: {site: left_tool0}, gain: 10.0, priority: 1}
  - {name: posture, type: posture, target: start, gain: 1.0, priority: 2}
constraints:
  - {type: joint_limits, position: true, velocity: true}
