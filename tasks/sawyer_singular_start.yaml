# A singular start (issue 14): the Sawyer from its stretched home pose, q = 0, where
# cond(J) is about 1e17, pulled back 0.27 m toward its base with J^+ and the runtime
# safety filter after it (MoveIt Servo's singularity slow-down and halt with its
# leaving-singularity allowance, velocity scaling, 0.1 rad joint-limit margins). Without
# the filter (qpik run sawyer_singular_start --no-safety) the same J^+ commands up to
# 288 rad/s on 40 steps; with it, no command leaves the velocity limits and the arm walks
# out of the singularity.
name: sawyer_singular_start
description: "Sawyer from its singular home pose, J^+ with runtime safety (Servo's thresholds)"
robot:
  model: sawyer
reference:
  type: waypoints
  waypoints:
    # The tool pose at q = 0, then 0.27 m back and 0.08 m up, the orientation kept.
    - {position: [1.0155, 0.1603, 0.317], quat: [-0.45451851, 0.54167662, -0.45452185, 0.54167264]}
    - {position: [0.75, 0.1603, 0.40]}
  duration: 3.0          # [s]
  profile: quintic
  dt: 0.01               # [s]
law: {name: quaternion, gain: 5.0}
resolver:
  name: pinv
  nullspace: {objective: manipulability, gain: 20.0}
start:
  q: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # [rad] the model's home: singular
safety: {singularity: true, velocity: scale, joint_limit_margin: 0.1}
