"""The benchmark's outputs: the Markdown report, CSV tables, plots, machine facts."""

from __future__ import annotations

import contextlib
import platform
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "BASELINE_COLUMNS",
    "LATENCY_COLUMNS",
    "SWEEP_COLUMNS",
    "fmt",
    "machine_info",
    "markdown_table",
    "plots",
    "report",
    "write_csv",
]


def machine_info() -> dict[str, str]:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    info = {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "os": platform.platform(),
    }
    for pkg in (
        "qpik",
        "numpy",
        "scipy",
        "numba",
        "mujoco",
        "mink",
        "qpsolvers",
        "daqp",
        "osqp",
        "proxsuite",
        "clarabel",
        "piqp",
        "highspy",
    ):
        with contextlib.suppress(metadata.PackageNotFoundError):
            info[pkg] = metadata.version(pkg)
    return info


def fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "-"
        return f"{v:.3g}" if abs(v) < 1e-2 or abs(v) >= 1e4 else f"{v:.2f}"
    return "-" if v is None else str(v)


def markdown_table(rows: list[dict], columns: Sequence[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(fmt(row.get(c)) for c in columns) + " |")
    return "\n".join(lines)


LATENCY_COLUMNS = [
    "case",
    "status",
    "step_median_us",
    "step_p95_us",
    "step_p99_us",
    "solve_median_us",
    "ratio_to_dls",
    "max_e_pos_mm",
    "rms_e_pos_mm",
    "max_e_ori_deg",
    "e_pos_near_singularity_mm",
    "max_joint_speed",
    "position_violation_steps",
    "velocity_violation_steps",
    "qp_rel_diff_median",
    "qp_rel_diff_max",
    "qp_fallback_steps",
]
SWEEP_COLUMNS = [
    "robot",
    "task",
    "start",
    "law",
    "resolver",
    "status",
    "max_e_pos_mm",
    "rms_e_pos_mm",
    "max_e_ori_deg",
    "max_joint_speed",
    "position_violation_steps",
    "velocity_violation_steps",
    "qp_fallback_steps",
]


def write_csv(rows: list[dict], columns: Sequence[str], path: Path) -> None:
    import csv

    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def plots(latency: list[dict], runners_ns: dict[str, np.ndarray], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    main = [k for k in runners_ns if not k.startswith("chain") and "[" not in k]
    if main:
        fig, ax = plt.subplots(figsize=(10, 0.32 * len(main) + 1.5))
        ax.boxplot([runners_ns[k] / 1e3 for k in main], orientation="horizontal", showfliers=False)
        ax.set_yticks(range(1, len(main) + 1), main, fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("whole control step [us] (log)")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "latency_boxplot.png", dpi=110)
        plt.close(fig)
        written.append(out / "latency_boxplot.png")
    scaling = [
        r
        for r in latency
        if r.get("status") == "ok" and (r["group"] == "scaling" or r["robot"] in ("ur10", "sawyer"))
    ]
    methods = {
        "dls": " dls",
        "pinv": (" pinv", " inverse"),
        "qp daqp": " qp daqp",
        "qp proxqp": " qp proxqp",
    }
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, suffix in methods.items():
        pts = sorted(
            (_joints(r["robot"]), r["step_median_us"])
            for r in scaling
            if r["case"].endswith(suffix)
        )
        if pts:
            ax.plot(*zip(*pts, strict=True), "o-", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("joints")
    ax.set_ylabel("median control step [us]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)
    plt.close(fig)
    written.append(out / "scaling.png")
    return written


def _met(met: bool | None) -> str:
    return "-" if met is None else ("yes" if met else "NO")


def _joints(robot: str) -> int:
    return {"ur10": 6, "sawyer": 7}.get(robot) or int(robot[5:])


def report(latency, sweep, parts, info, command, config, goals=(), source="", baseline=None) -> str:
    """The Markdown report of one benchmark run (``baseline``: the saved run compared)."""
    main = [r for r in latency if r["group"] == "main"]
    cons = [r for r in latency if r["group"] == "constraints"]
    scal = [
        r
        for r in latency
        if r["group"] == "scaling"
        or (
            r["group"] == "main"
            and r["case"].split(" ", 1)[1] in ("dls", "inverse", "pinv", "qp daqp", "qp proxqp")
        )
    ]
    lines = [
        "# qpik benchmark results",
        "",
        f"Command: `{command}`",
        "",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in info.items()),
        "",
        f"{config.steps} control steps per case (the seed path at about 1 kHz, dt = 0.996 ms; "
        f"synthetic chains: a 0.05 m square at 1 kHz), the first {config.warmup} left out of the "
        "latency statistics; all cases interleaved in one process, round robin in blocks of "
        f"{config.block} steps (so that drift hits every case alike while each case's data stays "
        "in cache for its block, as in a servo loop running one controller). `step` is the "
        "whole control step (kinematics, law, resolver, finiteness check, integration), `solve` "
        "the resolver alone; `ratio_to_dls` divides by the closed-form DLS step of the same robot "
        "from the same loop. Accuracy and safety are over all steps of the same runs. "
        "`qp_rel_diff_*`: QP vs closed form of the same law, over steps where no bound is active.",
        "",
        "## Targets, from the rows below",
        "",
        f"From `qpik/bench/targets.json`: {source}.",
        "",
        markdown_table(
            [{**g, "met": _met(g["met"])} for g in goals], ["goal", "measured", "target", "met"]
        ),
        "",
        "## Latency, accuracy, safety, agreement",
        "",
        markdown_table(main, LATENCY_COLUMNS),
        "",
        *_baseline_lines(main, baseline),
        "## Cost against the number of constraints (UR10, QP with DAQP)",
        "",
        markdown_table(
            cons, ["case", "step_median_us", "step_p95_us", "solve_median_us", "qp_limited_steps"]
        ),
        "",
        "## Cost against the number of joints",
        "",
        markdown_table(
            scal,
            ["case", "status", "step_median_us", "step_p95_us", "solve_median_us", "max_e_pos_mm"],
        ),
        "",
        "![latency](latency_boxplot.png) ![scaling](scaling.png)",
        "",
        "## Where the time goes (UR10, one step, median of 5000 calls per part)",
        "",
        markdown_table(parts, ["resolver", "part", "median_us"]),
        "",
        "Parts are timed alone, back to back, so they run warmer than inside the interleaved "
        "loop above and do not add up to it exactly. The step is the one controller's (a "
        "law's task as a stack of one): one compiled call for the kinematics "
        "(mj_kinematics by its address; no mj_comPos), the task's rows (its Jacobian from "
        "MuJoCo's joint axes, the law's error and v), the joint box and the level (the "
        "closed form, or the equality form, DAQP's C calls by address where a bound "
        "binds). The robot.update, law.problem and mj_jacSite rows are the same work done "
        "from Python, for comparison; the daqp package's own wrapper would add about 1.5 us "
        "(daqp.Model) to 2.5 us (daqp.solve) per step. Where the next microseconds are "
        "(each piece timed in a compiled loop on 2026-12-25, so without its dispatch): "
        "inside the call of about 2.5 us on the UR10, the level's arithmetic (the rank "
        "proof and the LU of a 6 x 6, about 0.6 us), mj_kinematics (0.4 us) and the task's "
        "rows (0.4 us); the call's dispatch from Python (about 0.5 us); the Python around it "
        "(the controller, the resolver, the one-call step: about 1 us); and, for the QP's "
        "DLS twin and weighted nullspace, the Hessian J^T J + (lambda^2 + w) I that DAQP "
        "refactors every step.",
        "",
    ]
    if sweep:
        lines += [
            "## Accuracy and safety sweep (whole tasks, parallel through joblib)",
            "",
            markdown_table(sweep, SWEEP_COLUMNS),
            "",
        ]
    return "\n".join(lines)


BASELINE_COLUMNS = ["case", "step_median_us", "baseline_step_median_us", "vs_baseline"]


def _baseline_lines(rows: list[dict], baseline: str | None) -> list[str]:
    """The step medians beside those of the saved run ``baseline`` (a results.json)."""
    compared = [r for r in rows if r.get("baseline_step_median_us") is not None]
    if not compared:
        return []
    return [
        f"Against the saved run `{baseline}` (same cases; medians drift by up to about 30 % "
        "between runs on this shared machine, so read ratios across many cases):",
        "",
        markdown_table(compared, BASELINE_COLUMNS),
        "",
    ]
