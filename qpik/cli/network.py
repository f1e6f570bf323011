"""``qpik robot-sim`` (a simulated remote robot) and ``qpik router`` (a Zenoh router for
services and clients on several machines)."""

from __future__ import annotations

import json
import threading
from typing import Annotated, Any

import typer

from qpik.cli.app import app, console, fail
from qpik.cli.service_options import (
    Connect,
    ConnectTo,
    Password,
    User,
    on_signals,
)
from qpik.errors import QpikError

__all__ = ["robot_sim", "router"]


@app.command("robot-sim")
def robot_sim(
    service: Annotated[
        str | None,
        typer.Argument(
            help="Service file whose robot, start and simulation to simulate (default: ur10)."
        ),
    ] = None,
    name: Annotated[str | None, typer.Option(help="The service it is the robot of.")] = None,
    rate: Annotated[float | None, typer.Option(help="[Hz] the robot's state rate.")] = None,
    listen: Annotated[
        list[str] | None,
        typer.Option("--listen", help="Zenoh endpoint to listen on (repeat; default: none)."),
    ] = None,
    connect: ConnectTo = None,
    watchdog: Annotated[
        float, typer.Option(help="[s] no command for this long: zero velocity.")
    ] = 0.05,
    user: User = None,
    password: Password = None,
) -> None:
    """A simulated robot (MuJoCo) on the network, for a service with --plant remote:
    publishes its joint state, applies the service's velocity commands, until a signal."""
    from qpik.service.robot.sim import RobotSim
    from qpik.service.spec import load_service

    overrides: dict[str, Any] = {"simulation.type": "physics"}
    if name is not None:
        overrides["service.name"] = name
    if rate is not None:
        overrides["service.rate"] = rate
    if not 0 < watchdog <= 10:
        fail("--watchdog: in (0, 10] s")
    try:
        spec = load_service(service, overrides)
        sim = RobotSim(spec, watchdog)
        sim.start(list(listen or []), list(connect or ["tcp/127.0.0.1:7447"]), user, password)
    except QpikError as exc:
        fail(str(exc))
        return
    stop = threading.Event()
    on_signals(lambda *_: stop.set())
    console.print(
        f"qpik robot-sim: the robot of service {spec.service.name!r} at {1 / spec.dt:g} Hz",
        highlight=False,
    )
    while not stop.is_set():
        stop.wait(0.2)
    report = sim.close()
    console.print(f"qpik robot-sim stopped: {json.dumps(report)}", highlight=False)


@app.command()
def router(
    listen: Annotated[
        list[str] | None,
        typer.Option(
            "--listen", help="Zenoh endpoint to listen on (repeat; default tcp/127.0.0.1:7446)."
        ),
    ] = None,
    connect: Connect = None,
    user: User = None,
    password: Password = None,
) -> None:
    """A Zenoh router (for services, robots and clients on several machines): listens on
    --listen (default tcp/127.0.0.1:7446) until a signal."""
    from qpik.service.wire.transport import open_session

    if (user is None) != (password is None):
        fail("--user and --password go together")
    endpoints = list(listen or ["tcp/127.0.0.1:7446"])
    try:
        session = open_session(
            endpoints, list(connect or []), None, user, password, require_auth=user is not None,
            mode="router",
        )  # fmt: skip
    except QpikError as exc:
        fail(str(exc))
        return
    stop = threading.Event()
    on_signals(lambda *_: stop.set())
    console.print(f"qpik router listening on {', '.join(endpoints)}", highlight=False)
    while not stop.is_set():
        stop.wait(0.2)
    session.close()
