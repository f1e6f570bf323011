"""The ``qpik`` command line: run tasks, compare and benchmark them, list what exists.

One module per group of commands (``run``, ``compare``, ``bench``, ``info``, ``serve``,
``client`` and ``client_goals``, ``network`` for robot-sim and the router, ``compile``), all on the
Typer app of :mod:`qpik.cli.app`.
"""

from __future__ import annotations

# The commands register on import, in the order `qpik --help` lists them.
# isort: off
from qpik.cli import bench, info, run, compare, serve, client, client_goals, network, compile  # noqa: F401

# isort: on
from qpik.cli.app import app, err_console

__all__ = ["app", "main"]


def _click_exceptions():
    """The click exceptions Typer raises (Typer 0.29 carries its own click)."""
    try:
        from typer._click import exceptions
    except ImportError:  # a Typer on the installed click
        from click import exceptions
    return exceptions


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``qpik`` script: a usage error (an unknown flag, a bad flag
    value, a missing argument) is one ``error:`` line naming the flag, exit code 2."""
    import sys

    import typer

    errors = _click_exceptions()
    command = typer.main.get_command(app)
    try:
        code = command.main(args=argv, prog_name="qpik", standalone_mode=False)
    except errors.NoArgsIsHelpError as exc:
        print(exc.ctx.get_help() if exc.ctx else "qpik --help")
        sys.exit(2)
    except errors.UsageError as exc:
        where = f" (see qpik {exc.ctx.info_name} --help)" if exc.ctx and exc.ctx.parent else ""
        err_console.print(
            f"[bold red]error:[/] {exc.format_message()}{where}", highlight=False, soft_wrap=True
        )
        sys.exit(2)
    except typer.Abort:
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)
