# Several tasks at once on the redundant Sawyer, as three strict levels:
#   0. the tool's position follows the seed path (three rows: the law's mask);
#   1. the elbow (body right_l3) holds its start height (one row: z);
#   2. a posture task pulls the joints back to the start configuration in the three
#      joint directions left.
# Each level is a QP solved in the optimal set of the levels above, with the joint limits
# as hard bounds, and compared at every step with its closed form, the task-priority
# pseudoinverse J1^+ v1 + (J2 N1)^+ (v2 - J2 J1^+ v1) + ... (summary.json:
# qp.max_qd_diff_rel_inactive; each task's errors under qp.tasks).
name: sawyer_stack_qp
description: "Tool position on the seed path, elbow height held below it, posture in what is left"
robot:
  model: sawyer
reference: {type: seed, zoffset: 0.0}
law: {name: quaternion, gain: 10.0, mask: [1, 1, 1, 0, 0, 0]}
resolver:
  name: qp
  solver: daqp
start:
  ik_guess: [-0.61, -0.06, -0.67, 1.49, -1.77, -0.68, 2.92]
tasks:
  - {name: tool, type: frame, target: path, priority: 0}
  - name: elbow
    type: frame
    frame: {body: right_l3}
    law: {name: quaternion, gain: 5.0, mask: [0, 0, 1, 0, 0, 0]}
    target: start
    priority: 1
  - {name: posture, type: posture, target: start, gain: 2.0, priority: 2}
constraints:
  - {type: joint_limits, position: true, velocity: true}
