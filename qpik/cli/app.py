"""The ``qpik`` Typer app and what its commands share: consoles, the one-line error,
number formatting."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from qpik.errors import QpikError
from qpik.paths import resolve_task

__all__ = ["app", "console", "err_console", "fail", "fmt", "open_viewer", "run_label", "task_path"]

app = typer.Typer(
    name="qpik",
    help="Task-space inverse-kinematics control of robot arms (the seed's IK laws).",
    no_args_is_help=True,
    rich_markup_mode=None,  # help texts carry units in brackets ([s], [m/s]): not markup
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


#: A Franka's address and real-time mode (``--plant franka``), for qpik run and qpik serve.
RobotAddress = Annotated[
    str | None, typer.Option(help="--plant franka: the robot's hostname or IP.")
]
RobotRealtime = Annotated[
    str | None, typer.Option(help="--plant franka: enforce (a real arm) or ignore (franky-sim).")
]


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        console.print(f"qpik {version('qpik')}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print qpik's version."
    ),
) -> None:
    """Task-space inverse-kinematics control of robot arms (the seed's IK laws)."""


def fail(message: str) -> None:
    """Print ``error: message`` on stderr and exit with code 2."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise typer.Exit(code=2)


def task_path(task: str | None) -> Path:
    """The task file a command was given (a path or a shipped task's name)."""
    try:
        return resolve_task(task)
    except QpikError as exc:
        fail(str(exc))
        raise AssertionError from None  # unreachable


def fmt(x: float, scale: float = 1.0, digits: int = 3) -> str:
    """``x * scale`` with ``digits`` decimals (``inf`` for a non-finite value)."""
    return "inf" if not math.isfinite(x) else f"{x * scale:.{digits}f}"


def run_label(text: str) -> str:
    """An entity-path-safe run label."""
    return "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in text) or "run"


def open_viewer(rrd: Path) -> None:
    """Open the Rerun viewer on ``rrd``; where none can be started, say so in one line
    (the recording is kept)."""
    from qpik.sinks.rerun_view import open_viewer as start_viewer

    problem = start_viewer(rrd)
    if problem:
        err_console.print(
            f"[yellow]warning:[/] no viewer could be started ({problem}); the recording is {rrd}",
            highlight=False,
            soft_wrap=True,
        )
