"""The accuracy figures of every shipped task: what the golden-figures test compares.

Run as a script to write ``tests/data/shipped_figures.json`` (only when a change of
behaviour is intended, and say so in the commit):
``python tests/golden.py``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TABLE = Path(__file__).resolve().parent / "data" / "shipped_figures.json"

#: Summary figures that must not change (not the timings).
KEYS = (
    "steps", "max_e_pos", "rms_e_pos", "final_e_pos", "max_e_ori", "rms_e_ori",
    "final_e_ori", "min_manipulability", "max_cond", "max_joint_speed",
)  # fmt: skip


def figures(summary: dict) -> dict:
    """The figures of one run's summary: errors, manipulability, cond, joint speeds,
    limit-violation counts, QP status counts and the closest geom pair."""
    out = {k: summary[k] for k in KEYS}
    out["limit_violations"] = summary["limit_violations"]
    if "qp" in summary:
        out["qp_status_counts"] = summary["qp"]["status_counts"]
    if "collision" in summary:
        out["collision"] = summary["collision"]
    return out


def shipped_tasks() -> list[Path]:
    return sorted((ROOT / "tasks").glob("*.yaml"))


def compute_one(name: str) -> dict:
    """The figures of shipped task ``name``."""
    import qpik

    return figures(qpik.run_task(ROOT / "tasks" / f"{name}.yaml").summary())


def compute() -> dict:
    return {p.stem: compute_one(p.stem) for p in shipped_tasks()}


if __name__ == "__main__":
    table = compute()
    TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"wrote {TABLE} ({len(table)} tasks)", file=sys.stderr)
