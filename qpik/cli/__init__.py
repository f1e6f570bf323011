"""The ``qpik`` command line: run tasks, compare and benchmark them, list what exists.

One module per group of commands (``run``, ``bench``, ``info``), all on the Typer app of
:mod:`qpik.cli.app`.
"""

from __future__ import annotations

from qpik.cli import bench, info, run  # noqa: F401 (the commands register on import)
from qpik.cli.app import app

__all__ = ["app", "main"]


def main() -> None:
    """Entry point of the ``qpik`` script."""
    app()
