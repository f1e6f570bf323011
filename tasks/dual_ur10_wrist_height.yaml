# Two UR10s (robots/dual_ur10.xml), three strict levels over the 12 joints:
#   0. the left tool's position follows a square (three rows: the law's mask), which
#      leaves the left arm three directions;
#   1. the left wrist (body left_wrist_1_link, at the wrist 1 joint) holds its start
#      height (one row: z) in them (its errors are in summary.json under qp.tasks);
#   2. a posture task pulls every joint back to its start: the right arm holds still,
#      the left one uses the directions left.
# Each level is a QP in the optimal set of the levels above, compared at every step with
# the task-priority pseudoinverse J1^+ v1 + (J2 N1)^+ (v2 - J2 J1^+ v1) + ...
name: dual_ur10_wrist_height
description: "Two UR10s: left tool on a square, left wrist height below it, posture below both"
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
law: {name: quaternion, gain: 20.0, mask: [1, 1, 1, 0, 0, 0]}
resolver:
  name: qp
  solver: daqp
  damping: 0.001
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0, 2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
tasks:
  - {name: tool, type: frame, target: path, priority: 0}
  - name: wrist
    type: frame
    frame: {body: left_wrist_1_link}
    law: {name: quaternion, gain: 5.0, mask: [0, 0, 1, 0, 0, 0]}
    target: start
    priority: 1
  - {name: posture, type: posture, target: start, gain: 2.0, priority: 2}
constraints:
  - {type: joint_limits, position: true, velocity: true}
