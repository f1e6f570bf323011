# Two UR10s on one base (robots/dual_ur10.xml), each tool on its own path at once: the
# left tool (the robot's tool, left_tool0) traces the task file's tool-down square, the
# right tool (right_tool0) a tool-down triangle of its own, as two frame tasks of one
# level over the 12 joints. The start reaches both paths' first poses at once. The QP
# keeps every joint inside its position and velocity limits and is compared at every step
# with the closed form (summary.json: qp.max_qd_diff_rel_inactive; each task's errors
# under qp.tasks).
name: dual_ur10_two_paths
description: "Two UR10s: the left tool on a square, the right on a triangle, one QP over 12 joints"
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
  - {name: left, type: frame, target: path}
  - name: right
    type: frame
    frame: {site: right_tool0}
    target:
      type: waypoints
      waypoints:
        - {position: [0.5, -0.6, 1.1], euler_zyx: [0.0, 3.141592653589793, 0.0]}
        - {position: [0.7, -0.5, 1.15]}
        - {position: [0.7, -0.7, 1.05]}
      closed: true
      durations: [1.5, 1.0, 1.5]    # [s]
      profile: quintic
constraints:
  - {type: joint_limits, position: true, velocity: true}
