"""What exists: ``qpik robots``, ``laws``, ``solvers``, ``tasks``, ``schema``."""

from __future__ import annotations

import json
import sys

from rich.markup import escape
from rich.table import Table

from qpik.cli.app import app, console
from qpik.config import TaskConfig
from qpik.laws import LAWS
from qpik.model.objectives import OBJECTIVES
from qpik.model.robot import BUILTIN_ROBOTS
from qpik.paths import data_dir, shipped_tasks
from qpik.resolvers import RESOLVERS

__all__ = ["laws", "robots", "schema", "solvers", "tasks"]


@app.command()
def robots() -> None:
    """List the shipped robots."""
    from qpik.model.robot import Robot, builtin_robot_path

    table = Table(title="robots (robots/)")
    for col in ("name", "file", "site", "joints", "description"):
        table.add_column(col)
    for spec in BUILTIN_ROBOTS.values():
        r = Robot(builtin_robot_path(spec.name), spec.site)
        table.add_row(spec.name, spec.file, spec.site, str(r.n), spec.description)
    console.print(table)


@app.command()
def laws() -> None:
    """List the IK laws, resolvers and nullspace objectives, with the seed's equations."""
    catalogues = (
        ("laws (law.name)", [(c.name, c.equations, c.summary) for c in LAWS.values()]),
        (
            "resolvers (resolver.name)",
            [(c.name, c.equations, c.summary) for c in RESOLVERS.values()],
        ),
        (
            "nullspace objectives (resolver.nullspace.objective)",
            [(c.name, c.equation, c.summary) for c in OBJECTIVES.values()],
        ),
    )
    for title, rows in catalogues:
        table = Table(title=title)
        for col in ("name", "seed", "what"):
            table.add_column(col)
        for row in rows:
            table.add_row(*row)
        console.print(table)


@app.command()
def solvers() -> None:
    """List the QP solvers installed here and how qpik calls them."""
    from qpik.resolvers.qp.backends import DIRECT, PIP_PACKAGES, SOLVER_OPTIONS, available_solvers

    installed = available_solvers()
    table = Table(title="QP solvers (resolver.solver)")
    for col in ("solver", "installed", "backend auto", "qpik's settings"):
        table.add_column(col)
    for name in sorted(set(installed) | set(SOLVER_OPTIONS)):
        here = name in installed
        how = "direct (workspace kept)" if name in DIRECT else "qpsolvers"
        if name == "daqp" and here:
            from qpik.resolvers.qp.backends.daqp_c import available as c_api

            how = "direct (C API, workspace kept)" if c_api() else "direct (daqp.Model)"
        settings = ", ".join(f"{k}={v}" for k, v in SOLVER_OPTIONS.get(name, {}).items()) or "-"
        status = "yes" if here else f"no: pip install {PIP_PACKAGES.get(name, name)}"
        table.add_row(name, escape(status), how, escape(settings))
    console.print(table)


@app.command()
def tasks() -> None:
    """List the shipped tasks."""
    from qpik.config import load_task_config

    table = Table(title=f"tasks ({data_dir('tasks')})")
    table.add_column("name")
    table.add_column("description")
    for name in shipped_tasks():
        cfg = load_task_config(data_dir("tasks") / f"{name}.yaml")
        table.add_row(name, cfg.description)
    console.print(table)


@app.command()
def schema() -> None:
    """Print the task config's JSON schema (for editors)."""
    sys.stdout.write(json.dumps(TaskConfig.model_json_schema(), indent=2) + "\n")
