"""The README's promises: its quick-start commands are what CI runs, its task table
names the shipped tasks."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _quick_start() -> list[str]:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Quick start.*?```bash\n(.*?)```", text, re.S)
    assert block, "README has no quick-start block"
    return [ln for ln in block.group(1).splitlines() if ln.strip()]


def test_quick_start_is_two_commands_that_ci_runs():
    """Two commands, each verbatim a line of .ci/run."""
    commands = _quick_start()
    assert len(commands) == 2
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    for command in commands:
        assert command in ci


def test_results_table_names_every_shipped_task():
    """Each task in tasks/ has a row in the README's results table."""
    text = (ROOT / "README.md").read_text()
    for task in (ROOT / "tasks").glob("*.yaml"):
        assert f"| {task.stem}" in text, task.stem


def test_python_examples_run(tmp_path, monkeypatch, capsys):
    """Every Python block of the README runs as written (from another folder), and the
    own-loop example converges on its target."""
    text = (ROOT / "README.md").read_text()
    # The client example needs a running service: tests/service/test_service_readme.py.
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "qpik.client" not in b]
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "runs" / "angle_axis" / "summary.json").is_file()
    error = float(capsys.readouterr().out.strip().splitlines()[-1])
    assert error < 1e-6  # [m]


def test_own_loop_example_is_about_fifteen_lines():
    """The own-loop example stays short enough to copy."""
    text = (ROOT / "README.md").read_text()
    section = text.split("### Use it in your own loop", 1)[1]
    block = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len([ln for ln in block.splitlines() if ln.strip()]) <= 15


def test_field_reference_is_the_schema():
    """The README's field table is `qpik schema --markdown`, generated from the config's
    own descriptions (so the two cannot drift)."""
    from qpik.config import fields_markdown

    text = (ROOT / "README.md").read_text()
    table = text.split("<!-- fields:start -->\n", 1)[1].split("\n<!-- fields:end -->", 1)[0]
    assert table == fields_markdown()
