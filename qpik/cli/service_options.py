"""The options and signal handling the service commands share (serve, client,
robot-sim, router)."""

from __future__ import annotations

import signal
from typing import Annotated

import typer

__all__ = [
    "Connect",
    "ConnectTo",
    "Json",
    "Listen",
    "Password",
    "Service_",
    "Timeout",
    "User",
    "on_signals",
]

Listen = Annotated[  # qpik serve's
    list[str] | None,
    typer.Option(
        "--listen", help="Zenoh endpoint to listen on (repeat; default tcp/127.0.0.1:7447)."
    ),
]
Connect = Annotated[
    list[str] | None, typer.Option("--connect", help="Zenoh endpoint to connect to (repeat).")
]
ConnectTo = Annotated[  # the clients' and robot-sim's: they connect to a service by default
    list[str] | None,
    typer.Option(
        "--connect", help="Zenoh endpoint to connect to (repeat; default tcp/127.0.0.1:7447)."
    ),
]

Service_ = Annotated[str, typer.Option("--service", "-s", help="The service's name.")]
Json = Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")]
User = Annotated[str | None, typer.Option(help="Zenoh user, for a service that needs one.")]
Password = Annotated[str | None, typer.Option(help="Zenoh password.")]
Timeout = Annotated[float, typer.Option(help="[s] how long to wait for a reply.")]


def on_signals(handler) -> None:
    """Call ``handler`` on SIGINT and SIGTERM."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)
