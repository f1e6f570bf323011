"""Zenoh for the service: sessions, key expressions, JSON payloads.

Every participant (the service, a remote robot, a client) is a Zenoh peer with multicast
scouting off: it listens where it is told (loopback by default) and connects to the
endpoints it is given, another peer or a Zenoh router. Key expressions, under
``qpik/<service name>/``:

==========================  =============================================================
``alive``                   liveliness token of a running service
``state``                   the state stream (JSON, at the telemetry rate)
``request/<kind>``          queries: status, move, servo, task, joints, switch,
                            configure, hold, stop, estop, resume
``robot/state``             a remote robot's joint state (float64: seq, stamp, q, qvel)
``robot/command``           the service's joint velocity command (float64: seq, echo, qd)
==========================  =============================================================
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

from qpik.errors import QpikError

__all__ = [
    "CONFIG_ENV",
    "DEFAULT_ENDPOINT",
    "ServiceUnavailable",
    "TransportError",
    "dumps",
    "key",
    "open_session",
]

#: Where a service listens, and a client connects, unless told otherwise.
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: The environment variable naming a Zenoh JSON5 config file that every qpik session
#: (serve, robot-sim, router, the clients) reads when it is given none.
CONFIG_ENV = "QPIK_ZENOH_CONFIG"


class TransportError(QpikError):
    """Zenoh could not open a session (a busy port, a bad endpoint, bad credentials)."""


class ServiceUnavailable(QpikError):
    """No service of that name answered (not running, or not reachable from here)."""


def key(service: str, *parts: str) -> str:
    """The key expression ``qpik/<service>/<parts...>``."""
    return "/".join(("qpik", service, *parts))


def dumps(value: Any) -> bytes:
    """Compact JSON (non-finite floats as null)."""
    from qpik.sinks.files import json_safe

    return json.dumps(json_safe(value), separators=(",", ":"), allow_nan=False).encode()


def open_session(
    listen: list[str] | None = None,
    connect: list[str] | None = None,
    config_file: str | None = None,
    user: str | None = None,
    password: str | None = None,
    require_auth: bool = False,
    mode: str = "peer",
):
    """A Zenoh session: a peer (or router) on ``listen``, connected to ``connect``.

    ``config_file`` (or, without one, the file named by ``$QPIK_ZENOH_CONFIG``) is a
    Zenoh JSON5 config read first: TLS certificates, QUIC, timeouts; the arguments
    override its endpoints and credentials. With ``user`` and ``password`` the session
    authenticates with them; with
    ``require_auth`` it also refuses every participant that does not present them.

    Raises:
        TransportError: Zenoh refused the config or could not listen (one line).
    """
    import zenoh

    config_file = config_file or os.environ.get(CONFIG_ENV) or None
    try:
        conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    except Exception as exc:  # zenoh reports a bad file as a generic error
        raise TransportError(f"zenoh config {config_file}: {_first_line(exc)}") from None
    try:
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        if listen is not None:
            conf.insert_json5("listen/endpoints", json.dumps(listen))
        if connect is not None:
            conf.insert_json5("connect/endpoints", json.dumps(connect))
        if user is not None and password is not None:
            auth: dict[str, str] = {"user": user, "password": password}
            if require_auth:
                auth["dictionary_file"] = _dictionary(user, password)
            conf.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    except Exception as exc:
        raise TransportError(f"zenoh config: {_first_line(exc)}") from None
    try:
        return zenoh.open(conf)
    except Exception as exc:
        raise TransportError(f"cannot open a zenoh session: {_first_line(exc)}") from None


def _dictionary(user: str, password: str) -> str:
    """A private file with the one ``user:password`` line Zenoh checks peers against."""
    fd, path = tempfile.mkstemp(prefix="qpik-auth-", suffix=".txt")
    with os.fdopen(fd, "w") as f:
        f.write(f"{user}:{password}\n")
    Path(path).chmod(0o600)
    return path


def _first_line(exc: BaseException) -> str:
    """One line of an error: Zenoh's config errors become ``line L:C: what``, without the
    pointer drawing and the Rust source location."""
    text = str(exc).strip() or type(exc).__name__
    m = re.search(r'msg: "(.*?)", location: Some\(Location \{ line: (\d+), column: (\d+)', text)
    if m:  # serde's JSON error
        return f"line {m[2]}:{m[3]}: {m[1]}"[:300]
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if lines[0].startswith("-->"):  # json5's parse error: where, then "= what"
        what = next((ln[1:].strip() for ln in lines if ln.startswith("=")), "syntax error")
        what = re.sub(r" at /\S+\.rs:\d+\.?$", "", what)
        return f"line {lines[0][3:].strip()}: {what}"[:300]
    return re.sub(r" at /\S+\.rs:\d+\.?$", "", lines[0])[:300]
