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
from qpik.resolvers.qp.status import STATUS_NAMES
from qpik.sinks.files import COLLISION_COLUMNS, QP_COLUMNS, SAFETY_COLUMNS, STEP_COLUMNS

ROOT = Path(__file__).resolve().parents[2]
TASKS = sorted((ROOT / "tasks").glob("*.yaml"))
runner = CliRunner()


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_each_shipped_task_runs(path, shipped_run):
    """qpik run TASK writes summary.json, steps.csv (one row per step, the documented
    columns) and both figures (the run the golden figures are read from); its verdict
    (and exit status, 3 when not done) says whether a limit was crossed or a waypoint
    was out of reach."""
    out, result = shipped_run(path.stem)
    summary = json.loads((out / "summary.json").read_text())
    lv = summary["limit_violations"]
    crossed = (
        lv["position_steps"] + lv["velocity_steps"] + len(summary.get("unreachable_waypoints", []))
    )
    assert summary["verdict"]["done"] == (crossed == 0)
    with (out / "steps.csv").open() as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header[: len(STEP_COLUMNS)] == STEP_COLUMNS
    rest = header[len(STEP_COLUMNS) :]
    if "qp" in summary:  # a QP run: the comparison columns, then the joints
        assert rest[: len(QP_COLUMNS)] == QP_COLUMNS
        rest = rest[len(QP_COLUMNS) :]
        status = [row[header.index("status")] for row in rows[1:]]
        assert set(status) <= set(STATUS_NAMES.values())
        tasks = summary["qp"].get("tasks")  # a stack: each task's error norms
        if tasks is not None:
            named = [h for h in rest if h.startswith("task_")]
            assert named and {h.split("_")[1] for h in named} <= set(tasks)
            assert rest[: len(named)] == named
            rest = rest[len(named) :]
            levels = [f"level{lv['priority']}_status" for lv in summary["qp"]["levels"]]
            assert rest[: len(levels)] == levels  # then each level's outcome per step
            from qpik.stack.level import LEVEL_STATUS

            for name in levels:
                col = [row[header.index(name)] for row in rows[1:]]
                assert set(col) <= set(LEVEL_STATUS)
                counts = next(
                    lv for lv in summary["qp"]["levels"] if f"level{lv['priority']}_status" == name
                )["status_counts"]
                assert {k: col.count(k) for k in set(col)} == counts
            rest = rest[len(levels) :]
    elif isinstance(summary.get("tasks"), dict):  # a closed form: task errors, no comparison
        named = [h for h in rest if h.startswith("task_")]
        assert named and {h.split("_")[1] for h in named} <= set(summary["tasks"])
        assert rest[: len(named)] == named
        rest = rest[len(named) :]
    if "safety" in summary:  # the safety filter's columns
        assert rest[: len(SAFETY_COLUMNS)] == SAFETY_COLUMNS
        rest = rest[len(SAFETY_COLUMNS) :]
    if "collision" in summary:  # the closest geom pair
        assert rest[: len(COLLISION_COLUMNS)] == COLLISION_COLUMNS
        rest = rest[len(COLLISION_COLUMNS) :]
        distance = [float(row[header.index("min_distance")]) for row in rows[1:]]
        assert min(distance) == summary["collision"]["min_distance"]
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
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert result.exit_code == (0 if summary["verdict"]["done"] else 3), result.output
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
    """qpik run with no argument runs the UR10 seed task as a QP into runs/ur10_seed_qp,
    inside the limits: done, exit 0."""
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["run", "--no-plots", "-q"])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "runs" / "ur10_seed_qp" / "summary.json").read_text())
    assert summary["task"] == "ur10_seed_qp" and summary["steps"] == 164
    assert summary["verdict"]["done"]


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


class _Done:
    """What a command left: exit code, stdout, stderr (as subprocess.run's result)."""

    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def _qpik_here(*args: str) -> _Done:
    """The CLI in this process (typer's runner): the same commands, without the 3 s of
    imports a fresh process pays; for the tests of what the commands write and print.
    The entry point itself is run as a process in the tests that use :func:`_qpik`."""
    from typer.testing import CliRunner

    from qpik.cli import app

    result = CliRunner().invoke(app, list(args))
    return _Done(result.exit_code, result.stdout, result.stderr)


def _qpik(*args: str, cwd: Path | None = None, env: dict | None = None):
    """The installed entry point, as a user runs it."""
    import os

    return subprocess.run(
        [sys.executable, "-m", "qpik.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, **(env or {})},
        timeout=300,
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "--bogus"], "--bogus"),
        (["run", "--gain", "abc"], "--gain"),
        (["bench", "--jobs", "x"], "--jobs"),
        (["nosuchcommand"], "nosuchcommand"),
    ],
)
def test_usage_errors_are_one_line_naming_the_flag(args, needle):
    """Unknown flags, bad flag values, unknown commands: one error line naming it, exit 2,
    no usage box."""
    proc = _qpik(*args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and needle in lines[0], proc.stderr
    assert "Usage" not in proc.stderr and "╭" not in proc.stderr


def test_version():
    """qpik --version prints the installed version."""
    from importlib.metadata import version

    proc = _qpik("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"qpik {version('qpik')}"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--resolver", "inverse", "--damping", "0.1"],
            "--damping: does not apply to resolver 'inverse'",
        ),
        (["--resolver", "pinv", "--solver", "osqp"], "--solver: does not apply to resolver 'pinv'"),
        (["--resolver", "pinv", "--priority", "weighted"], "--priority: does not apply"),
        (["--resolver", "inverse", "--no-limits"], "--limits: does not apply"),
        (["--gain", "-1"], "--gain: "),
        (
            ["--resolver", "qp", "--backend", "direct", "--solver", "clarabel"],
            "'direct' exists for",
        ),
        (["--substeps", "4", "ur10_physics_qp"], "--substeps: applies to the seed reference only"),
    ],
)
def test_flags_that_do_not_apply_are_refused_and_errors_name_the_flag(tmp_path, args, message):
    """A flag the task's resolver does not take is refused (never ignored); a bad flag
    value is reported under the flag's name, not the task file's field; nothing written."""
    task = [a for a in args if not a.startswith("-") and "_" in a]
    flags = [a for a in args if a not in task]
    out = tmp_path / "out"
    proc = _qpik("run", *(task or ["ur10_seed"]), *flags, "--out", str(out))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "ur10_seed.yaml" not in proc.stderr or not message.startswith("--gain")
    assert not out.exists()


def test_json_outputs(tmp_path):
    """--json on run, compare and the catalogues: plain JSON for programs (SI values,
    null where missing, no display units in the keys)."""
    run = json.loads(
        _qpik_here("run", "--json", "--no-rerun", "--no-plots", "--out", str(tmp_path / "r")).stdout
    )
    assert run["max_e_pos"] > 0 and isinstance(run["limit_violations"], dict)
    rows = json.loads(
        _qpik_here(
            "compare",
            "ur10_seed",
            "--resolvers",
            "dls,qp:daqp",
            "--json",
            "--out",
            str(tmp_path / "c"),
        ).stdout
    )
    assert [r["run"] for r in rows] == ["dls", "qp_daqp"]
    assert rows[0]["qp_max_rel_diff"] is None and rows[1]["qp_max_rel_diff"] < 1e-8
    assert all("[" not in key for key in rows[0])
    saved = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert saved == rows
    for command, key in (("solvers", "solver"), ("tasks", "name"), ("robots", "joints")):
        data = json.loads(_qpik_here(command, "--json").stdout)
        assert isinstance(data, list) and key in data[0]
    assert set(json.loads(_qpik_here("laws", "--json").stdout)) == {
        "laws",
        "resolvers",
        "objectives",
    }


def test_a_failed_run_leaves_the_folder_as_it_was(tmp_path):
    """--out onto a folder with an earlier run: a failing run changes nothing; a good one
    leaves exactly its own files (the old run.rrd of a --no-rerun run is gone); a folder
    with files qpik did not write is refused."""
    out = tmp_path / "out"
    assert _qpik_here("run", "--out", str(out), "--no-plots").returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert "run.rrd" in before
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "reference: {type: seed}\nstart: {q: [0, 0, 0, 0, 0, 0]}\nresolver: {name: inverse}\n"
    )
    proc = _qpik_here("run", str(bad), "--out", str(out), "--no-plots")
    assert proc.returncode == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _qpik_here("run", "--out", str(out), "--no-plots", "--no-rerun").returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["steps.csv", "summary.json"]
    (out / "notes.txt").write_text("mine")
    proc = _qpik_here("run", "--out", str(out))
    assert proc.returncode == 2 and "notes.txt" in proc.stderr
    assert _qpik_here("run", "--out", str(tmp_path / "bad.yaml")).returncode == 2


def test_spawn_without_a_display_keeps_the_recording(tmp_path):
    """--spawn where no viewer can start: exit 0, the recording written, one warning."""
    out = tmp_path / "s"
    proc = _qpik(
        "run",
        "--spawn",
        "--no-plots",
        "--out",
        str(out),
        env={"DISPLAY": "", "WAYLAND_DISPLAY": ""},
    )
    assert proc.returncode == 0, proc.stderr
    assert (out / "run.rrd").is_file()
    assert "no viewer could be started" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--jobs", "0"], "--jobs: a number of workers"),
        (["--out", "FILE"], "is a file, not a folder"),
        (["--report", "FILE/RESULTS.md"], "--report: "),
        (["--report", "MISSING"], "--report: "),
    ],
)
def test_bench_refuses_bad_outputs_before_measuring(tmp_path, args, message):
    """--jobs 0, --out onto a file, --report under a file or without the .md extension: one
    line, exit 2, nothing written."""
    (tmp_path / "FILE").write_text("x")
    args = [
        a.replace("FILE", str(tmp_path / "FILE")).replace("MISSING", str(tmp_path / "no"))
        for a in args
    ]
    out = ["--out", str(tmp_path / "b")] if "--out" not in args else []
    proc = _qpik("bench", "--steps", "20", "--no-sweep", *out, *args)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert not (tmp_path / "b").exists()


def test_an_unreachable_waypoint_is_reported(tmp_path):
    """A waypoint 3 m from the UR10's base: the summary lists it with its stretch, and
    the run says so in a warning line and a table row."""
    task = tmp_path / "far.yaml"
    task.write_text(
        "name: far\nrobot: {model: ur10, base: {position: [0, 0, 1]}}\n"
        "reference:\n  type: waypoints\n  duration: 2.0\n  dt: 0.01\n  waypoints:\n"
        "    - {position: [0.6, 0.0, 1.3], euler_zyx: [0, 3.14159, 0]}\n"
        "    - {position: [3.0, 0.0, 1.3]}\n"
        "    - {position: [0.6, 0.2, 1.3]}\n"
        "resolver: {name: qp}\n"
    )
    out = tmp_path / "out"
    proc = _qpik("run", str(task), "--out", str(out), "--no-plots", "--no-rerun")
    assert proc.returncode == 3, proc.stderr  # the task not done, its results written
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"]["failed"][0] == "waypoints out of reach: 1"
    (far,) = summary["unreachable_waypoints"]
    assert far["index"] == 1 and far["stretch"] == [0.0, 2.0]
    assert "waypoint 1" in proc.stderr and "out of reach" in proc.stderr
    assert "out of reach" in proc.stdout
