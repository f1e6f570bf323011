# A handover on two UR10s (robots/dual_ur10.xml): the left tool carries a part along a
# tool-down path between the arms, and the right tool is held 0.2 m below it, pointing up
# at it, as a relative frame task (right_tool0 in left_tool0's coordinates; both frames
# move). Both tasks share level 0; the start reaches the left tool's first pose with the
# right tool already in its grip pose. Joint position and velocity limits are hard bounds.
name: dual_ur10_handover
description: "Two UR10s: the right tool held 0.2 m below the moving left tool, facing it"
robot:
  model: dual_ur10
  base: {position: [0.0, 0.0, 1.0]}
reference:
  type: waypoints
  waypoints:
    - {position: [0.6, 0.15, 1.35], euler_zyx: [0.0, 3.141592653589793, 0.0]}
    - {position: [0.7, 0.0, 1.4]}
    - {position: [0.6, -0.15, 1.35], euler_zyx: [0.4, 3.141592653589793, 0.0]}
  closed: true
  durations: [1.5, 1.5, 2.0]   # [s]
  profile: quintic
  dt: 0.005                    # [s] control step
law: {name: quaternion, gain: 20.0}
resolver:
  name: qp
  solver: daqp
  damping: 0.001
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0, -2.81, -1.34, 2.52, -2.76, 1.57, 0.0]
tasks:
  - {name: carrier, type: frame, target: path}
  - name: grip
    type: relative_frame
    frame: {site: right_tool0}
    relative_to: {site: left_tool0}
    target: {position: [0.0, 0.0, 0.2], quat: [0.0, 1.0, 0.0, 0.0]}   # [m] in the left tool's axes: below it, turned to face it
    gain: 20.0
constraints:
  - {type: joint_limits, position: true, velocity: true}
