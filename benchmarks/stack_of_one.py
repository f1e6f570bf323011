"""One task, two controllers: the single-task path against the same task as a stack of one.

``python benchmarks/stack_of_one.py [STEPS]`` times, in one process and at the same joint
states (each task's own run), the median and p99 of STEPS (default 3000) whole controller
steps of each shipped task below, run as its task file says (a law and a resolver: the
single-task controller) and as a stack of one frame task on the path
(``tasks: [{type: frame, target: path}]``, the same law and resolver; a nullspace
objective as an objective task a level below):

* ``ur10_waypoints_1khz`` with ``resolver: qp`` (DAQP) and with ``resolver: pinv`` (the
  1 kHz task of issue 38; its file's own resolver is ``inverse``, the pinv twin for a
  square Jacobian);
* ``ur10_seed_qp`` (DAQP, position and velocity limits) and ``ur10_seed`` (inverse: pinv
  as a stack);
* ``fr3_square`` (DAQP with acceleration limits, seven joints);
* ``sawyer_seed`` (pinv with the manipulability gradient in the nullspace, Eq. 6 and 10):
  as a stack, the tool and an objective task a level below it.

The rows are timed in turn, 50 states at a time (``stack_dual.interleaved``): the ratios,
each to the row above it, hold better than the times on a shared machine.
"""

from __future__ import annotations

import sys

from stack import _states
from stack_dual import interleaved

from qpik.config import read_task_dict
from qpik.paths import data_dir
from qpik.task import load_task

ONE = [{"name": "tool", "type": "frame", "target": "path"}]
#: Eq. 6 as a stack: the manipulability gradient (Eq. 10, gain 50) a level below the tool.
EQ6 = [*ONE, {"name": "w", "type": "objective", "objective": "manipulability", "gain": 50.0}]
CASES = [
    ("ur10_waypoints_1khz", {"resolver": {"name": "qp", "solver": "daqp"}}, ONE),
    ("ur10_waypoints_1khz", {"resolver": {"name": "pinv"}}, ONE),
    ("ur10_seed_qp", {}, ONE),
    ("ur10_seed", {"resolver": {"name": "pinv"}}, ONE),
    ("fr3_square", {}, ONE),
    ("sawyer_seed", {}, EQ6),
]


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    print("| task, resolver | single task [us] | stack of one [us] | ratio | p99s [us] |")
    print("|---|---|---|---|---|")
    for name, changes, tasks in CASES:
        data = {**read_task_dict(data_dir("tasks") / f"{name}.yaml"), **changes}
        single = load_task(data)
        resolver = {k: v for k, v in data["resolver"].items() if k != "nullspace"}
        one = load_task({**data, "resolver": resolver, "tasks": tasks})
        assert one.controller.resolver.one_call is not None  # (the stack's one-call step)
        states = _states(single, steps)
        rows = {}
        for label, task in (("single", single), ("one", one)):
            c = task.controller
            c.reset()
            rows[label] = (lambda k, st, c=c: c.step(*st), states)
        got = interleaved(rows)
        (s50, s99), (o50, o99) = got["single"], got["one"]
        resolver = data["resolver"]["name"]
        print(
            f"| {name}, {resolver} | {s50:.1f} | {o50:.1f} | {o50 / s50:.2f} | {s99:.1f}, {o99:.1f} |"
        )


if __name__ == "__main__":
    main()
