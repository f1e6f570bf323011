"""The qpik command line, end to end: runs, outputs, listings, and one-line errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from qpik.cli import app
from qpik.sinks.files import QP_COLUMNS, STEP_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
TASKS = sorted((ROOT / "tasks").glob("*.yaml"))
runner = CliRunner()


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_each_shipped_task_runs(path, tmp_path):
    """qpik run TASK writes summary.json, steps.csv (one row per step, the documented
    columns) and both figures."""
    out = tmp_path / path.stem
    result = runner.invoke(app, ["run", str(path), "--out", str(out)])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    with (out / "steps.csv").open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[: len(STEP_COLUMNS)] == STEP_COLUMNS
    rest = header[len(STEP_COLUMNS) :]
    if "qp" in summary:  # a QP run: the comparison columns, then the joints
        assert rest[: len(QP_COLUMNS)] == QP_COLUMNS
        rest = rest[len(QP_COLUMNS) :]
        status = [row[header.index("status")] for row in rows[1:]]
        assert set(status) <= {"ok", "limited", "fallback", "failed"}
    joints = [h[2:] for h in header if h.startswith("q_")]
    expected = [f"q_{j}" for j in joints] + [f"qd_{j}" for j in joints]
    if "physics" in summary:  # measured velocity, servo torque, measured position
        expected += [f"{p}_{j}" for p in ("qv", "tau", "qm") for j in joints]
        if "switches" in summary["physics"]:
            expected.append("controller")
    assert rest == expected
    assert len(rows) - 1 == summary["steps"]
    assert (out / "figure3.png").stat().st_size > 10_000
    assert (out / "figure4.png").stat().st_size > 10_000
    assert "max position error" in result.output


def test_overrides_change_the_run(tmp_path):
    """--law, --resolver, --damping reach the run and its summary."""
    result = runner.invoke(
        app,
        [
            "run",
            "ur10_seed",
            "--law",
            "angle_axis",
            "--resolver",
            "dls",
            "--damping",
            "0.1",
            "--out",
            str(tmp_path),
            "--no-plots",
        ],
    )
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert (summary["law"], summary["resolver"]) == ("angle_axis", "dls")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", "no_such_task.yaml"], "task file not found"),
        (["run", "ur10_seed", "--law", "nope"], "law.name"),
        (["run", "ur10_seed", "--gain", "-3"], "law.gain"),
        (["run", "sawyer_seed", "--resolver", "inverse"], "resolver.name"),
        (["run", "ur10_seed", "--nullspace-gain", "3"], "--nullspace"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, expected):
    """Bad task files and flags: exit code 2, one 'error:' line naming the cause."""
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert expected in lines[0]


def test_no_traceback_from_the_real_entry_point(tmp_path):
    """The installed entry point on a broken task: no Python traceback, exit 2."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nreference: {type: seed, tfinal: .nan}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "run", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "reference.tfinal" in proc.stderr


@pytest.mark.parametrize(
    ("command", "expected"),
    [("robots", "sawyer"), ("laws", "Eq. 24-27"), ("tasks", "ur10_seed"), ("solvers", "C API")],
)
def test_listings(command, expected):
    """qpik robots / laws / tasks / solvers list what exists (DAQP's path included)."""
    result = runner.invoke(app, [command])
    assert result.exit_code == 0 and expected in result.output


def test_schema_is_json():
    """qpik schema prints the JSON schema."""
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    assert "reference" in json.loads(result.output)["properties"]


def test_run_without_argument_runs_the_default_task(tmp_path, monkeypatch):
    """qpik run with no argument runs the UR10 seed task into runs/ur10_seed."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["run", "--no-plots", "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "runs" / "ur10_seed" / "summary.json").read_text())
    assert summary["task"] == "ur10_seed" and summary["steps"] == 164


def test_bench_command_runs_and_names_its_targets(tmp_path):
    """qpik bench (a few steps, no sweep): exit 0, the latency table, and the targets with
    the file they come from; report.md and results.json written."""
    out = tmp_path / "bench"
    result = CliRunner().invoke(
        app, ["bench", "--steps", "40", "--no-sweep", "--out", str(out)], terminal_width=200
    )
    assert result.exit_code == 0, result.output
    flat = "".join(result.output.split())  # rich wraps the table cells
    assert "targets(qpik/bench/targets.json:" in flat and "ur10" in flat
    assert "targets.json" in (out / "report.md").read_text()
    assert (out / "results.json").is_file()
