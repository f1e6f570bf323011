# The seed's controller sequence, in MuJoCo: start from the UR10's home pose, move to the
# IK start with the joint position controller, switch to the IK velocity controller
# (quaternion law, QP) for the tool-down square, then switch back to hold, like
# `rosservice call .../switch_controller` in the seed. A misspelt strict request changes
# nothing; a best-effort one skips the unknown name.
name: ur10_physics_switching
description: "Controller switching in MuJoCo: move to start, IK velocity control, hold"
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
  durations: [1.0, 1.5, 1.0, 1.5]
  profile: quintic
  dt: 0.001
law: {name: quaternion, gain: 20.0}
resolver: {name: qp, solver: daqp}
start:
  ik_guess: [2.81, -1.34, 2.52, -2.76, -1.57, 0.0]
simulation:
  type: physics
  gravity: true
  payload: 1.0
  initial_q: [1.5708, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]   # home, arm toward +y
  script:
    duration: 9.5
    controllers:
      - {name: move_to_start, type: joint_trajectory, target: start, duration: 2.0}
      - {name: ik_velocity, type: ik}
      - {name: hold, type: joint_trajectory, target: hold, duration: 0.3}
    switches:
      - {at: 0.0, start: [move_to_start]}
      - {at: 2.5, start: [ik_velocity], stop: [move_to_start], strictness: strict}
      - {at: 5.0, start: [hld], stop: [ik_velocity], strictness: strict}          # typo: rejected
      - {at: 8.5, start: [hold, extra], stop: [ik_velocity], strictness: best_effort}
