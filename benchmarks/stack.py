"""Several tasks at once: the stack's step against one task and against mink.

``python benchmarks/stack.py [STEPS]`` times, in one process and at the same joint states
(the Sawyer along ``sawyer_stack_qp``'s path), the median of STEPS control steps (default
2000) of:

* ``qpik QP, 1 task``: the tool's pose alone, a ``law:`` task file's QP (DAQP): the one
  controller's stack of one (``qpik stack, 1 level`` until 2026-12-25, when the single-task
  QP beside it went; RESULTS.md's older tables have both);
* ``qpik stack, 3 levels``: ``sawyer_stack_qp`` (tool position, elbow height, posture:
  three strict levels, three QPs and the closed form each step);
* ``qpik stack, 3 tasks in 1 weighted level``: the same three tasks as one weighted QP
  (weights 1, 1, 1e-2), the problem mink solves;
* ``qpik stack closed form, 3 levels``: the same stack, resolver ``pinv``;
* ``mink, 3 tasks``: mink's ``solve_ik`` on the same three tasks as one weighted QP
  (weights 1, 1, 1e-2; DAQP), with its configuration and velocity limits.

Each row's time is the controller's whole step (kinematics, rows, solve). Ratios are to
the first row. The rows are timed in turn, 50 states at a time (``stack_dual.interleaved``):
the machine's load falls on all of them alike, and the ratios hold better than the times.
"""

from __future__ import annotations

import sys

import numpy as np
from stack_dual import interleaved, print_table

from qpik.config import read_task_dict
from qpik.paths import data_dir
from qpik.task import load_task


def _states(task, steps):
    """The run's joint states and samples (the path driven once, kinematically)."""
    results = task.run()
    idx = np.linspace(0, len(results.q) - 1, steps).astype(int)
    return [(results.q[i].copy(), task.reference.sample(int(i))) for i in idx]


def _mink_step(task):
    import mink

    robot, model = task.robot, task.robot.model
    cfg = mink.Configuration(model)
    tool = mink.FrameTask(robot.site_name, "site", position_cost=1.0, orientation_cost=0.0)
    elbow = mink.FrameTask("right_l3", "body", position_cost=[0, 0, 1], orientation_cost=0.0)
    posture = mink.PostureTask(model, cost=1e-1)
    cfg.update(task.q0)
    elbow.set_target(cfg.get_transform_frame_to_world("right_l3", "body"))
    posture.set_target(cfg.q)
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(robot.joint_names, robot.v_max, strict=True))),
    ]
    dt = task.reference.dt

    def step(q, sample):
        cfg.update(q)
        tool.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3(sample.quat), sample.position)
        )
        return mink.solve_ik(cfg, [tool, elbow, posture], dt, "daqp", limits=limits)

    return step


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    stack = load_task("sawyer_stack_qp")
    states = _states(stack, steps)
    single = load_task("sawyer_stack_qp", {"tasks": None, "constraints": None})
    pinv = load_task("sawyer_stack_qp", {"resolver.name": "pinv", "constraints": None})
    weighted = read_task_dict(data_dir("tasks") / "sawyer_stack_qp.yaml")
    for task, weight in zip(weighted["tasks"], (1.0, 1.0, 1e-2), strict=True):
        task.update(priority=0, weight=weight)
    rows = {
        "qpik QP, 1 task": single.controller,
        "qpik stack, 3 levels": stack.controller,
        "qpik stack, 3 tasks in 1 weighted level (mink's problem)": load_task(weighted).controller,
        "qpik stack closed form, 3 levels": pinv.controller,
    }
    timed = {}
    for name, controller in rows.items():
        controller.reset()
        timed[name] = (lambda k, st, c=controller: c.step(*st), states)
    mink_step = _mink_step(stack)
    timed["mink, 3 tasks (one weighted QP)"] = (lambda k, st: mink_step(*st), states)
    print_table(f"{steps} steps, Sawyer", interleaved(timed))


if __name__ == "__main__":
    main()
