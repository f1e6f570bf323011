"""Compiling ahead of time (:mod:`qpik.warm`, ``qpik compile``, the install's hook): after
it, a run compiles nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from qpik.paths import data_dir, shipped_tasks

ROOT = Path(__file__).resolve().parents[1]

#: Runs its argument's code with a count of the qpik kernels numba compiles (not loads
#: from the cache) while it runs; prints the count last.
COUNTING = """
import json, sys
from numba.core import event
compiled = []
class Count(event.Listener):
    def on_start(self, ev):
        fn = getattr(ev.data.get("dispatcher"), "py_func", None)
        if fn is not None and fn.__module__.startswith("qpik"):
            compiled.append(fn.__qualname__)
    def on_end(self, ev):
        pass
event.register("numba:compile", Count())
try:
    exec(sys.argv[1])
except SystemExit:
    pass
print(json.dumps(compiled))
"""


def _compiled(code: str, cache: Path) -> list[str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "NUMBA_DISABLE_JIT": "0"}
    proc = subprocess.run(
        [sys.executable, "-c", COUNTING, code],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_run_after_warm_task_compiles_no_kernel(tmp_path):
    """warm_task compiles the kernels of a run into an empty cache (so the count can be
    non-zero), and the ``qpik run`` that follows in a fresh process compiles none: each
    one it calls is loaded from the cache."""
    cache = tmp_path / "cache"
    warmed = _compiled("from qpik.warm import warm_task; warm_task('ur10_seed_qp')", cache)
    assert len(warmed) >= 5, warmed
    run = (
        "from qpik.cli import main; "
        f"main(['run', 'ur10_seed_qp', '-q', '--no-plots', '--no-rerun', '--out', "
        f"{str(tmp_path / 'out')!r}])"
    )
    assert _compiled(run, cache) == []
    # and a task it did not warm does compile (the count sees compiles at all)
    assert _compiled(run.replace("ur10_seed_qp", "ur10_obstacle_qp"), cache) != []


def test_the_pieces_are_every_shipped_task_service_and_the_franka_plant():
    """What compile_all warms: each shipped task and service file once, and the Franka
    plant (a new shipped task is warmed without a line of code)."""
    from qpik.warm import _pieces

    pieces = _pieces()
    services = sorted(p.stem for p in data_dir("services").glob("*.yaml"))
    assert [n for k, n in pieces if k == "task"] == shipped_tasks()
    assert [n for k, n in pieces if k == "service"] == services
    assert [k for k, _ in pieces].count("franka") == 1


def test_qpik_compile_refuses_with_the_jit_off(tmp_path):
    """``qpik compile`` in pure-Python mode: nothing to compile, one error line, exit 2."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "NUMBA_CACHE_DIR": str(tmp_path)}
    proc = subprocess.run(
        [sys.executable, "-m", "qpik", "compile"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "NUMBA_DISABLE_JIT" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_editable_install_runs_the_warm_up():
    """pyproject.toml wires hatch_build.py into the wheel target with qpik's runtime
    dependencies in its environment, and the hook runs ``python -m qpik.warm`` for an
    editable build only, keeping pip's PYTHONPATH."""
    import tomllib

    hook = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["hatch"]["build"][
        "targets"
    ]["wheel"]["hooks"]["custom"]
    assert hook == {"path": "hatch_build.py", "require-runtime-dependencies": True}
    text = (ROOT / "hatch_build.py").read_text()
    assert 'version != "editable"' in text and '"-m", "qpik.warm"' in text
    assert 'os.environ.get("PYTHONPATH")' in text


def test_a_piece_that_fails_is_named_and_the_others_go_on():
    """A piece that cannot run (here a task that is not shipped) comes back as a failure
    naming it and why, in one line, instead of ending the compile of the others."""
    from qpik.warm import _warm

    c = _warm(("task", "no_such_task"))
    assert c.name == "no_such_task" and c.failure is not None
    assert "no_such_task" in c.failure and "\n" not in c.failure
