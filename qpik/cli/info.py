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
        r = Robot(builtin_robot_path(spec.name), spec.site, chains=spec.chains)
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
            from qpik.resolvers.qp.backends.daqp_api import available as c_api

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
        from qpik.service.wire import api, state
        from qpik.service.wire.docs import service_markdown

        if markdown:
            sys.stdout.write(service_markdown())
            return
        schemas = {
            "service": api.ServiceConfig.model_json_schema(),
            "requests": {k: m.model_json_schema() for k, m in api.REQUESTS.items()},
            "state": state.StateMsg.model_json_schema(),
        }
        sys.stdout.write(json.dumps(schemas, indent=2) + "\n")
        return
    if markdown:
        from qpik.config import fields_markdown

        sys.stdout.write(fields_markdown() + "\n")
        return
    from qpik.config import TaskConfig

    sys.stdout.write(json.dumps(TaskConfig.model_json_schema(), indent=2) + "\n")


@app.command()
def robot(
    model: Annotated[str, typer.Argument(help="A URDF or MJCF file, or a shipped robot's name.")],
    as_json: JsonFlag = False,
    png: Annotated[
        str | None, typer.Option(help="Write a PNG of the arm at home here (MuJoCo offscreen).")
    ] = None,
    package: Annotated[
        list[str] | None,
        typer.Option(help="NAME=FOLDER: a ROS package for package://NAME/ meshes (repeatable)."),
    ] = None,
    tool: Annotated[
        list[str] | None,
        typer.Option(
            help="The task's tool: a body or site (repeat for several: a stack, one frame "
            "task each)."
        ),
    ] = None,
    out: Annotated[
        str | None, typer.Option(help="Write the suggested task file here (.yaml).")
    ] = None,
) -> None:
    """Inspect a robot model: its joints (kind; position, velocity and effort limits;
    mimics), the chains, the frames a task can use as its tool, their poses at home, the
    candidate tools, and a task file to start from (for --tool, or the likeliest arm's
    tool), which runs as written."""
    import os
    from pathlib import Path

    from qpik.cli.app import fail
    from qpik.errors import QpikError

    os.environ.setdefault("MUJOCO_GL", "egl")  # the PNG without a display
    from qpik.model.inspect import inspect_model, render_home
    from qpik.model.robot import BUILTIN_ROBOTS, builtin_robot_path

    packages = {}
    for item in package or []:
        name, sep, folder = item.partition("=")
        if not sep or not name or not folder:
            fail(f"--package: NAME=FOLDER, got {item!r}")
        if not Path(folder).expanduser().is_dir():
            fail(f"--package: no folder {folder}")
        packages[name] = Path(folder).expanduser()
    path = builtin_robot_path(model) if model in BUILTIN_ROBOTS else Path(model)
    try:
        from qpik.sinks.outputs import check_output_file

        if png is not None:  # before the model loads, not after
            check_output_file(Path(png), "--png", {".png"})
        if out is not None:
            check_output_file(Path(out), "--out", {".yaml", ".yml"})
        report = inspect_model(path, packages or None)
        if tool:
            from qpik.model.suggest import suggest_task, task_yaml

            task = suggest_task(report, list(tool), packages or None)
            report["task"] = task_yaml(task, task["description"])
            report["no_task"] = None
        if out is not None:
            if report["task"] is None:
                raise QpikError(f"--out: no task to write: {report['no_task']}")
            Path(out).expanduser().write_text(report["task"])
        if png is not None:
            render_home(path, png, packages or None)
    except QpikError as exc:
        fail(str(exc))
        return
    if as_json:
        sys.stdout.write(json.dumps(report) + "\n")
        return
    table = Table(title=f"joints of {report['name']} ({report['file']})")
    for col in ("joint", "type", "body", "range [rad|m]", "velocity", "effort", "mimic"):
        table.add_column(col)
    for j in report["joints"]:
        rng = "-" if j["range"] is None else f"[{j['range'][0]:.4g}, {j['range'][1]:.4g}]"
        mimic = (
            "-"
            if j["mimic"] is None
            else (f"{j['mimic']['offset']:+g} + {j['mimic']['multiplier']:g} {j['mimic']['joint']}")
        )
        table.add_row(
            *(
                escape(str(v))
                for v in (
                    j["name"],
                    j["type"],
                    j["body"],
                    rng,
                    "none" if j["velocity"] is None else f"{j['velocity']:g}",
                    "-" if j["effort"] is None else f"{j['effort']:g}",
                    mimic,
                )
            )
        )
    console.print(table)
    if report["floating_base"]:
        console.print(
            f"floating base: joint {report['floating_base']} (qpik refuses it: fix the base)"
        )
    if report["no_velocity_limit"]:
        console.print(
            "no velocity limit (give robot.velocity_limits): "
            + ", ".join(report["no_velocity_limit"]),
            highlight=False,
        )
    if report["fixed_joints"]:
        console.print(
            "fixed joints (their links stay frames): " + ", ".join(report["fixed_joints"]),
            highlight=False,
        )
    chains = Table(title="chains (the tool picks one: robot.frame.body)")
    chains.add_column("tool")
    chains.add_column("joints")
    for c in report["chains"]:
        chains.add_row(escape(c["tool"]), escape(f"{len(c['joints'])}: " + ", ".join(c["joints"])))
    console.print(chains)
    frames = Table(title="frames usable as tools, at home")
    for col in ("kind", "name", "position [m]", "quat [w, x, y, z]"):
        frames.add_column(col)
    for f in report["frames"]:
        frames.add_row(f["kind"], escape(f["name"]), str(f["position"]), str(f["quat"]))
    console.print(frames)
    for w in report["warnings"]:
        console.print(f"warning: {w}", highlight=False)
    others = [c for c in report["candidates"][1:]]
    if others and not tool:
        console.print(
            "other tools (--tool): "
            + ", ".join(
                f"{c['tool']} ({c['joints']} joints{'' if c['likely'] else ', not an arm'})"
                for c in others[:12]
            )
            + (", ..." if len(others) > 12 else ""),
            highlight=False,
            soft_wrap=True,
        )
    if report["task"]:
        console.print("a task file to start from (qpik run it as it is):", highlight=False)
        sys.stdout.write(report["task"])  # (never wrapped: it is pasted or piped)
        sys.stdout.flush()
    elif report["no_task"]:
        console.print(f"no task suggested: {report['no_task']}", highlight=False, soft_wrap=True)
    for written in (png, out):
        if written is not None:
            console.print(f"wrote {written}", highlight=False)
