"""The one controller's step against another commit's, and against the floor.

Usage: ``python benchmarks/one_controller.py [--against REV] [--rounds N] [--states N]``

Each round runs one process per version (this checkout, then ``REV``'s, in a temporary
git worktree), in turn. A process builds each task below, runs it on the kinematic plant
for ``--states`` steps, keeping each step's joints and path sample, then times
``Controller.step`` at each of those states (its own ``perf_counter_ns`` around each call)
and, at the same states, the floor (``qpik.bench.floor``: three MuJoCo calls and one DAQP
box QP). A version's figure is the median over its steps; the floor's ratio is taken in
the same process, so the machine's speed, which can change by 1.4x between processes,
cancels out. Between versions the ratio is the median of the rounds' ratios.

Prints a Markdown table with the date and the machine.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (task file, resolver override or None, label)
CASES = [
    ("ur10_seed_qp", None, "ur10_seed_qp, qp"),
    ("ur10_waypoints_1khz", {"name": "qp"}, "ur10_waypoints_1khz, qp"),
    ("ur10_waypoints_1khz", None, "ur10_waypoints_1khz, inverse"),
    ("ur10_seed", None, "ur10_seed, inverse"),
    ("fr3_square", None, "fr3_square, qp (acceleration limits)"),
    ("sawyer_seed", None, "sawyer_seed, pinv (Eq. 6)"),
    ("sawyer_seed_qp", None, "sawyer_seed_qp, qp (Eq. 6, strict)"),
]

CHILD = r"""
import json, sys, time
import numpy as np
from qpik.bench.floor import FloorDriver
from qpik.config import load_task_config, parse_task_config
from qpik.task import build_task

cases, states = json.loads(sys.argv[1]), int(sys.argv[2])
out = {}
for name, resolver, label in cases:
    path = f"tasks/{name}.yaml"
    if resolver is None:
        t = build_task(load_task_config(path))
    else:
        import yaml
        data = yaml.safe_load(open(path))
        data["resolver"] = resolver
        t = build_task(parse_task_config(data, source=path))
    c, ref = t.controller, t.reference
    N = min(states, len(ref) - 1)
    q = t.q0.copy()
    qs, ss = [], []
    c.reset()
    for k in range(N):
        qs.append(q.copy()); ss.append(ref.sample(k))
        c.at_step(k)
        q = q + c.step(q, ref.sample(k)) * ref.dt
    floor = FloorDriver(t.robot, t.q0)
    clock = time.perf_counter_ns
    step, low = [], []
    for _ in range(4):  # rounds over the same states
        c.reset()
        for k in range(N):
            c.at_step(k)
            t0 = clock(); c.step(qs[k], ss[k]); step.append(clock() - t0)
        for k in range(N):
            t0 = clock(); floor.update(qs[k], qs[k], k, 0.0, ref.dt); low.append(clock() - t0)
    out[label] = [float(np.median(step)) / 1e3, float(np.median(low)) / 1e3]
print(json.dumps(out))
"""


def _run(tree: Path, states: int) -> dict[str, list[float]]:
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(CASES), str(states)],
        cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if proc.returncode != 0:
        raise SystemExit(f"{tree}: {proc.stderr.strip().splitlines()[-1]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--against", help="a git revision to compare with")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--states", type=int, default=2000)
    args = parser.parse_args()
    trees = {"this": ROOT}
    scratch = None
    if args.against:
        scratch = Path(tempfile.mkdtemp(prefix="qpik-against-")) / "tree"
        subprocess.run(
            [
                "git",
                "-C",
                str(ROOT),
                "worktree",
                "add",
                "-f",
                "--detach",
                str(scratch),
                args.against,
            ],
            check=True,
            capture_output=True,
        )
        trees["against"] = scratch
    runs: dict[str, list[dict[str, list[float]]]] = {k: [] for k in trees}
    try:
        for _ in range(args.rounds):
            for label, tree in trees.items():
                runs[label].append(_run(tree, args.states))
    finally:
        if scratch is not None:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(scratch)],
                capture_output=True,
            )

    def med(values: list[float]) -> float:
        values = sorted(values)
        return values[len(values) // 2]

    print(
        f"{date.today().isoformat()}, {platform.processor() or platform.machine()}, "
        f"python {platform.python_version()}: {args.rounds} rounds, {args.states} states a "
        f"task, medians{'; against ' + args.against if args.against else ''}\n"
    )
    head = "| task, resolver | step [us] | floor [us] | step / floor |"
    rule = "|---|---|---|---|"
    if args.against:
        head += f" {args.against} [us] | {args.against} / floor | this / {args.against} |"
        rule += "---|---|---|"
    print(head)
    print(rule)
    for _, _, label in CASES:
        this = runs["this"]
        row = (
            f"| {label} | {med([r[label][0] for r in this]):.2f} | "
            f"{med([r[label][1] for r in this]):.2f} | "
            f"{med([r[label][0] / r[label][1] for r in this]):.2f} |"
        )
        if args.against:
            other = runs["against"]
            ratio = med([a[label][0] / b[label][0] for a, b in zip(this, other, strict=True)])
            row += (
                f" {med([r[label][0] for r in other]):.2f} | "
                f"{med([r[label][0] / r[label][1] for r in other]):.2f} | {ratio:.2f} |"
            )
        print(row)


if __name__ == "__main__":
    main()
