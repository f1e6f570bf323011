"""Latency: every case interleaved in one process, round robin in blocks of steps, so that
machine drift hits every case alike while each case runs warm within its block (as a
servo loop running one controller does); medians and tails after a warm-up; ratios to
the closed-form DLS step of the same robot from the same loop. Plus the breakdown of one
UR10 step into its calls."""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from qpik.bench.cases import BenchConfig, Case, chain_task, seed_task
from qpik.bench.runner import CaseRunner, make_runner
from qpik.config import parse_task_config
from qpik.laws._kernels import quaternion_task_of
from qpik.task import build_task

__all__ = ["breakdown", "run_latency"]


def _stats(ns: np.ndarray) -> dict[str, float]:
    us = ns / 1e3
    return {
        "median": float(np.median(us)),
        "p95": float(np.percentile(us, 95)),
        "p99": float(np.percentile(us, 99)),
    }


def _row(r: CaseRunner, warmup: int) -> dict[str, Any]:
    row: dict[str, Any] = {"case": r.case.label, "robot": r.case.robot, "group": r.case.group}
    if r.failed is not None:
        row["status"] = f"failed: {r.failed}"
        return row
    sl = slice(warmup, r.N)
    whole, solve = _stats(r.log.cycle_ns[sl]), _stats(r.solve[sl])
    row.update(
        status="ok",
        step_median_us=whole["median"],
        step_p95_us=whole["p95"],
        step_p99_us=whole["p99"],
    )
    row.update(
        solve_median_us=solve["median"], solve_p95_us=solve["p95"], solve_p99_us=solve["p99"]
    )
    res = r.results()
    s = res.summary()
    cond = res.cond
    high = cond >= np.percentile(cond, 95)
    lv = s["limit_violations"]
    row.update(
        max_e_pos_mm=1e3 * s["max_e_pos"],
        rms_e_pos_mm=1e3 * s["rms_e_pos"],
        max_e_ori_deg=math.degrees(s["max_e_ori"]),
        rms_e_ori_deg=math.degrees(s["rms_e_ori"]),
        max_cond=float(np.nanmax(np.where(np.isfinite(cond), cond, np.nan))),
        e_pos_near_singularity_mm=1e3 * float(res.e_pos[high].max()),
        max_joint_speed=s["max_joint_speed"],
        position_violation_steps=lv["position_steps"],
        position_violation_worst=lv["position_worst"],
        velocity_violation_steps=lv["velocity_steps"],
        velocity_violation_worst=lv["velocity_worst"],
    )
    if "qp" in s:
        qp = s["qp"]
        row.update(
            qp_rel_diff_median=qp["median_qd_diff_rel_inactive"],
            qp_rel_diff_max=qp["max_qd_diff_rel_inactive"],
            qp_fallback_steps=qp["status_counts"]["fallback"],
            qp_failed_steps=qp["status_counts"]["failed"],
            qp_limited_steps=qp["status_counts"]["limited"],
            qp_recovering_steps=qp["status_counts"]["recovering"],
        )
    return row


def run_latency(
    cases: Sequence[Case],
    config: BenchConfig,
    tasks: dict[str, dict] | None = None,
    progress: Callable[[int, int], None] | None = None,
    raw: dict[str, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """Time all cases interleaved; one row per case (failures as rows, not crashes).

    ``raw``, if given, receives each case's step times [ns] after the warm-up."""
    workdir = Path(tempfile.mkdtemp(prefix="qpik-bench-"))
    tasks = dict(tasks or {})
    for case in cases:
        if case.robot not in tasks:
            if case.robot.startswith("chain"):
                tasks[case.robot] = chain_task(int(case.robot[5:]), workdir)
            else:
                tasks[case.robot] = seed_task(case.robot, config.steps)
    runners: list[CaseRunner] = []
    broken: list[dict] = []
    for case in cases:
        try:
            runners.append(make_runner(case, tasks, config.steps))
        except Exception as exc:  # a broken case is a failure row, not a crash
            broken.append(
                {
                    "case": case.label,
                    "robot": case.robot,
                    "group": case.group,
                    "status": f"failed: {exc}",
                }
            )
    steps = max((r.N for r in runners), default=0)
    block = max(1, config.block)
    for start in range(0, steps, block):
        for r in runners:
            for k in range(start, min(start + block, r.N)):
                if r.failed is not None:
                    break
                try:
                    r.step(k)
                except Exception as exc:
                    r.failed = f"step {k}: {exc}"
        if progress is not None:
            progress(min(start + block, steps), steps)
    rows = []
    for r in runners:
        warmup = min(config.warmup, max(0, r.N - 1))
        rows.append(_row(r, warmup))
        if raw is not None and r.failed is None:
            raw[r.case.label] = r.log.cycle_ns[warmup : r.N].astype(float)
    rows += broken
    # Ratios to the closed-form DLS step of the same robot, from the same loop.
    dls = {
        row["robot"]: row["step_median_us"]
        for row in rows
        if row["case"].endswith(" dls") and row["status"] == "ok"
    }
    for row in rows:
        if row.get("status") == "ok" and row["robot"] in dls:
            row["ratio_to_dls"] = row["step_median_us"] / dls[row["robot"]]
    return rows


def breakdown(
    calls: int = 5000, progress: Callable[[int, int], None] | None = None
) -> list[dict[str, Any]]:
    """Where one UR10 step's time goes (median of ``calls`` calls each) [us]."""
    data = seed_task("ur10", 100)
    out: list[dict[str, Any]] = []
    resolvers: tuple[tuple[str, dict[str, Any]], ...] = (
        ("dls", {"name": "dls", "damping": 0.05}),
        ("qp daqp", {"name": "qp"}),
    )
    for i, (label, resolver) in enumerate(resolvers):
        out += _breakdown_for(label, resolver, data, calls)
        if progress is not None:
            progress(i + 1, len(resolvers))
    return out


def _breakdown_for(label: str, resolver: dict, data: dict, calls: int) -> list[dict[str, Any]]:
    import ctypes

    import daqp
    import mujoco

    t = build_task(parse_task_config({**data, "resolver": resolver}))
    robot, law, res = t.robot, t.controller.law, t.controller.resolver
    q, s = t.q0, t.reference.sample(100)
    robot.update(q)
    pb = law.problem(s)
    m, d = robot.model, robot.data
    err, v, quat, k = np.empty(7), np.empty(6), robot.quat().copy(), np.ones(6)
    parts: dict[str, Callable[[], Any]] = {
        "whole controller step": lambda: t.controller.step(q, s),
        "robot.update (qpos, mj_kinematics; mj_comPos when a Jacobian is asked)": lambda: (
            robot.update(q)
        ),
        "  mj_kinematics": lambda: mujoco.mj_kinematics(m, d),
        "  mj_comPos": lambda: mujoco.mj_comPos(m, d),
        "law.problem (quaternion error, v)": lambda: law.problem(s),
        "  mj_jacSite (robot.jacobian)": lambda: robot.jacobian(),
        "  for comparison: mju_mat2Quat (robot.quat)": lambda: robot.quat(),
        "  quaternion, errors and v (quaternion_task_of kernel)": lambda: quaternion_task_of(
            s.position, robot.position, s.quat, robot.rotation_flat, quat, k, s.twist, err, v
        ),
        f"resolver.solve ({label}: the task's rows and its level, one call)": lambda: res.solve(
            q, s
        ),
    }
    box = res.joint_limits.box if res.qp and res.joint_limits is not None else None
    if box is not None:
        box.update(q, None)
        lb, ub = box.lb, box.ub
        up, lo = np.concatenate([ub, pb.v]), np.concatenate([lb, pb.v])
        sense = np.zeros(12, dtype=ctypes.c_int)
        sense[6:] = 5
        eye, zero = np.eye(6), np.zeros(6)
        model = daqp.Model()
        model.setup(eye, zero, pb.J.copy(), up.copy(), lo.copy(), sense)
        parts["  bounds (position, velocity: velocity_box kernel)"] = lambda: box.update(q, None)
        parts["  for comparison: daqp.Model update + solve (same QP)"] = lambda: (
            model.update(A=pb.J, bupper=up, blower=lo),
            model.solve(),
        )
        parts["  for comparison: daqp.solve (one call, same QP)"] = lambda: daqp.solve(
            eye, zero, pb.J, up, lo, sense
        )
    out = []
    clock = time.perf_counter_ns
    for name, fn in parts.items():
        for _ in range(200):
            fn()
        samples = np.empty(calls)
        for i in range(calls):
            t0 = clock()
            fn()
            samples[i] = clock() - t0
        out.append({"resolver": label, "part": name, "median_us": float(np.median(samples)) / 1e3})
    return out
