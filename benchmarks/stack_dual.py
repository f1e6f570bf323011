"""Several tasks on the two-arm UR10, against mink, and the cost against the task count.

``python benchmarks/stack_dual.py [STEPS]`` times, in one process, the median and p99 of
STEPS (default 2000) whole controller steps (kinematics, every task's rows, the solve) at
the joint states of one ``dual_ur10_two_paths`` run:

* ``qpik QP, 1 task``: the left tool's pose alone, a ``law:`` task file's QP (DAQP: the
  one controller's stack of one), on the
  left arm (``robots/ur10.xml``: the same arm, six joints), the reference row;
* ``qpik stack, 2 levels``: both tools' poses (level 0) and a posture over the 12 joints
  (level 1), joint position and velocity limits as hard bounds;
* ``mink, 3 tasks``: ``mink.solve_ik`` on the same two frame tasks and posture as one
  weighted QP (posture cost 1e-2; DAQP), with its configuration and velocity limits;

then the cost of one level of ``k`` position tasks (k = 1 to 8 frames on both arms, three
rows each, joint limits), written as a table and as ``benchmarks/latest/stack_tasks.png``.
The rows are timed in turn, 50 states at a time (:func:`interleaved`), so that the
machine's load falls on all of them alike: the ratios, taken so in one process, hold
better than the times.
"""

from __future__ import annotations

import copy
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from qpik.config import read_task_dict
from qpik.paths import data_dir
from qpik.task import load_task

_clock = time.perf_counter_ns
OUT = Path(__file__).resolve().parent / "latest" / "stack_tasks.png"
#: Frames of the scaling rows, in the order they are added (sites, then bodies).
FRAMES = [
    ("site", "left_tool0"),
    ("site", "right_tool0"),
    ("body", "left_wrist_1_link"),
    ("body", "right_wrist_1_link"),
    ("body", "left_forearm_link"),
    ("body", "right_forearm_link"),
    ("body", "left_upper_arm_link"),
    ("body", "right_upper_arm_link"),
]


BLOCK = 50  # states timed for one row before the next row's turn


def interleaved(rows: dict, block: int = BLOCK) -> dict[str, tuple[float, float]]:
    """Median and p99 [us] of each row's ``step(k, state)`` over its states, the rows
    timed in turn, ``block`` consecutive states at a time: a shared machine's load, which
    comes and goes, falls on every row alike. Each block starts with one untimed call (its
    first state), so that a row's caches are as warm as in a control loop that runs it
    alone; else the first call of every block, cold, would be the p99 of a 50-state block.
    ``rows``: name -> (step, states)."""
    times: dict[str, list[int]] = {name: [] for name in rows}
    count = min(len(states) for _, states in rows.values())
    for start in range(0, count, block):
        for name, (step, states) in rows.items():
            ts = times[name]
            step(start, states[start])  # (untimed: the block's caches)
            for k in range(start, min(start + block, count)):
                t0 = _clock()
                step(k, states[k])
                ts.append(_clock() - t0)
    return {
        name: (statistics.median(ts) / 1e3, float(np.percentile(ts, 99)) / 1e3)
        for name, ts in times.items()
    }


def print_table(title: str, figures: dict[str, tuple[float, float]]) -> None:
    """A markdown table of the rows' median and p99 [us], with each median's ratio to the
    first row's."""
    first = next(iter(figures.values()))[0]
    print(f"| {title} | median step [us] | p99 [us] | ratio |")
    print("|---|---|---|---|")
    for name, (p50, p99) in figures.items():
        print(f"| {name} | {p50:.1f} | {p99:.1f} | {p50 / first:.2f} |")


def _stack_step(task):
    c, ref = task.controller, task.reference

    def step(k, q):
        c.at_step(k)
        return c.step(q, ref.sample(min(k, len(ref) - 1)))

    c.reset()
    return step


def _dual(posture: bool) -> dict:
    data = read_task_dict(data_dir("tasks") / "dual_ur10_two_paths.yaml")
    if posture:
        data["tasks"].append(
            {"name": "posture", "type": "posture", "target": "start", "gain": 1.0, "priority": 1}
        )
    return data


def _mink_step(task, right_track):
    import mink

    robot, model = task.robot, task.robot.model
    cfg = mink.Configuration(model)
    left = mink.FrameTask("left_tool0", "site", position_cost=1.0, orientation_cost=1.0)
    right = mink.FrameTask("right_tool0", "site", position_cost=1.0, orientation_cost=1.0)
    posture = mink.PostureTask(model, cost=1e-2)
    cfg.update(task.q0)
    posture.set_target(cfg.q)
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, dict(zip(robot.joint_names, robot.v_max, strict=True))),
    ]
    ref, dt = task.reference, task.reference.dt

    def step(k, q):
        cfg.update(q)
        s, r = ref.sample(min(k, len(ref) - 1)), right_track.sample(min(k, len(right_track) - 1))
        left.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(s.quat), s.position))
        right.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(r.quat), r.position))
        return mink.solve_ik(cfg, [left, right, posture], dt, "daqp", limits=limits)

    return step


def _scaling(states, steps: int) -> list[tuple[int, float, float]]:
    """One level of k position tasks (k = 1..8), each frame held 2 cm off where it is."""
    rows = {}
    base = _dual(False)
    for k in range(1, len(FRAMES) + 1):
        data = copy.deepcopy(base)
        tasks = [{"name": "tool", "type": "frame", "target": "path"}]
        for i, (kind, name) in enumerate(FRAMES[1:k]):
            tasks.append(
                {
                    "name": f"f{i}",
                    "type": "frame",
                    "frame": {kind: name},
                    "target": "start",
                    "law": {"name": "quaternion", "gain": 5.0, "mask": [1, 1, 1, 0, 0, 0]},
                }
            )
        data["tasks"] = tasks
        data["law"]["mask"] = [1, 1, 1, 0, 0, 0]
        rows[k] = (_stack_step(load_task(data)), states[:steps])
    return [(k, *figures) for k, figures in interleaved(rows).items()]


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
    stack = load_task(_dual(True))
    results = stack.run()
    idx = np.linspace(0, len(results.q) - 1, steps).astype(int)
    states = [results.q[i].copy() for i in idx]
    right = next(t for t in stack.controller.tasks if t.name == "right").track

    one = read_task_dict(data_dir("tasks") / "ur10_waypoints_1khz.yaml")
    one["reference"] = _dual(False)["reference"]
    one["robot"] = {"model": "ur10", "base": {"position": [0.0, 0.6, 1.0]}}
    one["resolver"] = {"name": "qp", "solver": "daqp", "damping": 0.001}
    one["start"] = {"ik_guess": _dual(False)["start"]["ik_guess"][:6]}
    single = load_task(one)
    single_states = [q[:6].copy() for q in states]

    rows = {
        "qpik QP, 1 task (one arm)": (_stack_step(single), single_states),
        "qpik stack, 2 levels (2 frames, posture)": (_stack_step(stack), states),
        "mink, 3 tasks (one weighted QP)": (_mink_step(stack, right), states),
    }
    print_table(f"{steps} steps, two UR10s", interleaved(rows))
    print()
    print("| position tasks in one level | median step [us] | p99 [us] |")
    print("|---|---|---|")
    rows = _scaling(states, min(steps, 1000))
    for k, p50, p99 in rows:
        print(f"| {k} | {p50:.1f} | {p99:.1f} |")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ks = [r[0] for r in rows]
    ax.plot(ks, [r[1] for r in rows], "o-", label="median")
    ax.plot(ks, [r[2] for r in rows], "s--", label="p99")
    ax.set_xlabel("position tasks in one level (two UR10s, 12 joints)")
    ax.set_ylabel("controller step [us]")
    ax.set_ylim(bottom=0)
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(OUT, dpi=110)
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main()
