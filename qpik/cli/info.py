"""What exists: ``qpik robots``, ``laws``, ``solvers``, ``tasks``, ``schema``."""

from __future__ import annotations

import json
import sys
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from qpik.cli.app import app, console
from qpik.paths import data_dir, shipped_tasks

__all__ = ["laws", "robots", "schema", "solvers", "tasks"]


JsonFlag = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def _emit(title: str, columns: tuple[str, ...], rows: list[tuple], as_json: bool) -> None:
    """One catalogue: a table, or with ``--json`` a list of objects keyed by column."""
    if as_json:
        sys.stdout.write(json.dumps([dict(zip(columns, r, strict=True)) for r in rows]) + "\n")
        return
    table = Table(title=title)
    for col in columns:
        table.add_column(col)
    for row in rows:
        table.add_row(*(escape(str(v)) for v in row))
    console.print(table)


@app.command()
def robots(as_json: JsonFlag = False) -> None:
    """List the shipped robots."""
    from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path

    rows = []
    for spec in BUILTIN_ROBOTS.values():
        r = Robot(builtin_robot_path(spec.name), spec.site)
        rows.append((spec.name, spec.file, spec.site, r.n, spec.description))
    _emit("robots (robots/)", ("name", "file", "site", "joints", "description"), rows, as_json)


@app.command()
def laws(as_json: JsonFlag = False) -> None:
    """List the IK laws, resolvers and nullspace objectives, with the seed's equations."""
    from qpik.laws import LAWS
    from qpik.model.objectives import OBJECTIVES
    from qpik.resolvers import RESOLVERS

    catalogues = {
        "laws (law.name)": [(c.name, c.equations, c.summary) for c in LAWS.values()],
        "resolvers (resolver.name)": [(c.name, c.equations, c.summary) for c in RESOLVERS.values()],
        "nullspace objectives (resolver.nullspace.objective)": [
            (c.name, c.equation, c.summary) for c in OBJECTIVES.values()
        ],
    }
    columns = ("name", "seed", "what")
    if as_json:
        keys = ("laws", "resolvers", "objectives")
        data = {
            key: [dict(zip(columns, r, strict=True)) for r in rows]
            for key, rows in zip(keys, catalogues.values(), strict=True)
        }
        sys.stdout.write(json.dumps(data) + "\n")
        return
    for title, rows in catalogues.items():
        _emit(title, columns, rows, False)


@app.command()
def solvers(as_json: JsonFlag = False) -> None:
    """List the QP solvers installed here and how qpik calls them."""
    from qpik.resolvers.qp.backends import DIRECT, PIP_PACKAGES, SOLVER_OPTIONS, available_solvers

    installed = available_solvers()
    rows = []
    for name in sorted(set(installed) | set(SOLVER_OPTIONS)):
        here = name in installed
        how = "direct (workspace kept)" if name in DIRECT else "qpsolvers"
        if name == "daqp" and here:
            from qpik.resolvers.qp.backends.daqp_c import available as c_api

            how = "direct (C API, workspace kept)" if c_api() else "direct (daqp.Model)"
        settings = ", ".join(f"{k}={v}" for k, v in SOLVER_OPTIONS.get(name, {}).items()) or "-"
        status = "yes" if here else f"no: pip install {PIP_PACKAGES.get(name, name)}"
        rows.append((name, status, how, settings))
    columns = ("solver", "installed", "backend auto", "qpik's settings")
    _emit("QP solvers (resolver.solver)", columns, rows, as_json)


@app.command()
def tasks(as_json: JsonFlag = False) -> None:
    """List the shipped tasks."""
    from qpik.config import load_task_config

    rows = [
        (name, load_task_config(data_dir("tasks") / f"{name}.yaml").description)
        for name in shipped_tasks()
    ]
    _emit(f"tasks ({data_dir('tasks')})", ("name", "description"), rows, as_json)


@app.command()
def schema(
    markdown: Annotated[
        bool, typer.Option(help="A Markdown table of every field instead of the JSON schema.")
    ] = False,
    service: Annotated[
        bool, typer.Option(help="The service's messages (requests, state, service block).")
    ] = False,
) -> None:
    """Print the task config's JSON schema (for editors), every field described."""
    if service:
        from qpik.service import api
        from qpik.service.docs import service_markdown

        if markdown:
            sys.stdout.write(service_markdown())
            return
        schemas = {
            "service": api.ServiceConfig.model_json_schema(),
            "requests": {k: m.model_json_schema() for k, m in api.REQUESTS.items()},
            "state": api.StateMsg.model_json_schema(),
        }
        sys.stdout.write(json.dumps(schemas, indent=2) + "\n")
        return
    if markdown:
        from qpik.config import fields_markdown

        sys.stdout.write(fields_markdown() + "\n")
        return
    from qpik.config import TaskConfig

    sys.stdout.write(json.dumps(TaskConfig.model_json_schema(), indent=2) + "\n")
