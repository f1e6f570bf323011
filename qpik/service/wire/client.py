"""The Python client of a running service: one method per request, the state stream as a
callback or an iterator, blocking variants that wait for a goal's outcome.

Example::

    from qpik.client import Client

    with Client("arm") as arm:
        arm.move_to([0.6, 0.0, 1.2], euler_zyx=[0, 3.1416, 0], duration=2.0, wait=True)
        arm.servo(linear=[0.05, 0, 0])          # repeat at any rate; silence stops it
        print(arm.status()["q"])
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from qpik.errors import ConfigError, QpikError
from qpik.service.wire.client_requests import ClientRequests
from qpik.service.wire.stream import StateStream
from qpik.service.wire.transport import (
    DEFAULT_ENDPOINT,
    ServiceUnavailable,
    await_link,
    check_seconds,
    check_service_name,
    dumps,
    key,
    open_session,
)

__all__ = ["Client", "GoalFailed", "RequestError", "ServiceUnavailable"]


class RequestError(QpikError):
    """The service refused a request; the message is its one-line reason."""


class GoalFailed(QpikError):
    """A goal ended without reaching its target (the message says why)."""


def _check_finite(where: str, value: Any) -> None:
    """Refuse NaN and inf anywhere in a request (JSON has neither: sent as null, the
    service would take its default instead).

    Raises:
        ConfigError: The first non-finite number, named by its dotted field.
    """
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(f"{where}.{k}", v)
    elif isinstance(value, list | tuple | np.ndarray):
        for i, v in enumerate(value):
            _check_finite(f"{where}[{i}]", v)
    elif isinstance(value, float | np.floating) and not math.isfinite(value):
        raise ConfigError(f"{where}: {value} is not a finite number")


class Client(ClientRequests):
    """A connection to the service ``service``.

    Args:
        service: The service's name (its key prefix ``qpik/<service>/``).
        connect: Zenoh endpoints to reach it (the service, or a router); one string is
            one endpoint.
        user: The user, for a service that requires credentials (with ``password``).
        password: The user's password (both or neither).
        timeout: [s] how long a request waits for its reply (finite, positive).
        config_file: A Zenoh JSON5 config file read first.
        client_id: Who this client is to the service (one client commands at a time;
            default: its Zenoh session's id, unique to this object).

    Raises:
        ConfigError: A service name with a wildcard, an endpoint that is not one, a
            timeout that is not a positive number, a user without a password.
        TransportError: Zenoh could not open the session.
    """

    def __init__(
        self,
        service: str = "arm",
        connect: Sequence[str] = (DEFAULT_ENDPOINT,),
        user: str | None = None,
        password: str | None = None,
        timeout: float = 5.0,
        config_file: str | None = None,
        client_id: str | None = None,
    ) -> None:
        self.service = check_service_name("service", service)
        self.timeout = check_seconds("timeout", timeout)
        endpoints = [connect] if isinstance(connect, str) else list(connect)
        self.session = open_session([], endpoints, config_file, user, password)
        #: This client's identity on every request (the service lets one client command
        #: the arm at a time: :mod:`qpik.service.server.ownership`): ``client_id``, else
        #: its Zenoh session's id.
        self.client_id = client_id or str(self.session.zid())
        self._lock = threading.Lock()
        self._stream = StateStream(self.session, self.service)
        self._queriers: dict[str, Any] = {}  # per request kind, declared on first use
        self._endpoints = endpoints
        self._linked = False  # a peer or router answered (checked at the first request)

    def _await_link(self) -> None:
        """Wait (once, at most the timeout) until Zenoh is linked to something at the
        client's endpoints.

        Raises:
            ServiceUnavailable: Nothing answered there in time (it says it timed out).
        """
        if not self._linked:
            await_link(self.session, self._endpoints, self.timeout, "connect")
            self._linked = True

    def close(self) -> None:
        """Close the session."""
        if self.session is not None:
            self._stream.close()
            self._queriers.clear()
            self.session.close()
            self.session = None

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- requests -------------------------------------------------------------------------

    def request(
        self, kind: str, payload: dict | bytes | None = None, timeout: float | None = None
    ) -> dict:
        """Send one request; its reply (``ok`` true).

        Raises:
            ServiceUnavailable: No reply within the timeout.
            RequestError: The service refused it (its reason).
        """
        if not isinstance(payload, bytes):
            _check_finite(kind, payload or {})
        self._await_link()
        body = payload if isinstance(payload, bytes) else dumps(payload or {})
        wait = self.timeout if timeout is None else check_seconds("timeout", timeout)
        me = self.client_id.encode()
        querier = self._querier(kind)
        routed = self._await_route(querier, wait)
        if timeout is None and routed == wait:  # the querier's own timeout is the client's
            replies = querier.get(payload=body, attachment=me)
        else:
            replies = self.session.get(
                key(self.service, "request", kind), payload=body, timeout=routed, attachment=me
            )
        for reply in replies:
            if reply.ok is None:
                continue
            answer = json.loads(reply.ok.payload.to_bytes())
            if not answer.get("ok"):
                raise RequestError(answer.get("error", "refused"))
            return answer
        raise self._unavailable(wait)

    def _await_route(self, querier, wait: float) -> float:
        """Wait until Zenoh has a route to the service's queryable for ``querier`` (at most
        ``wait`` [s]); the time left for the reply [s] (``wait`` itself if routed at once).

        A query sent before the route exists ends at once with no reply, and the service
        never sees it: through a router, a service's declaration can take a moment to
        reach a client that just linked. So nothing is sent until the route is there.

        Raises:
            ServiceUnavailable: No route within ``wait``: no such service is reachable.
        """
        if querier.matching_status.matching:
            return wait
        deadline = time.monotonic() + wait
        while not querier.matching_status.matching:
            if time.monotonic() >= deadline:
                raise self._unavailable(wait)
            time.sleep(0.005)
        return max(deadline - time.monotonic(), 1e-3)

    def _unavailable(self, wait: float) -> ServiceUnavailable:
        """The one line for no answer (no route, or no reply) within ``wait`` [s]."""
        return ServiceUnavailable(
            f"no service {self.service!r} answered within {wait:g} s (is qpik serve running, "
            "and --connect pointing at it?)"
        )

    def _querier(self, kind: str):
        """The Zenoh querier of request ``kind``: its route resolved once, sent without
        batching (``express``), the reply handed over as it arrives (no consolidation,
        which would hold it until the query ends); about 0.1 ms less per request on
        loopback than a ``session.get``."""
        querier = self._queriers.get(kind)
        if querier is None:
            import zenoh

            with self._lock:
                querier = self._queriers.get(kind)
                if querier is None:
                    querier = self._queriers[kind] = self.session.declare_querier(
                        key(self.service, "request", kind),
                        timeout=self.timeout,
                        express=True,
                        consolidation=zenoh.ConsolidationMode.NONE,
                    )
        return querier

    def subscribe(self, callback: Callable[[dict], None]) -> None:
        """Call ``callback(state)`` for every state the service publishes (on Zenoh's
        thread: keep it short). A state has t, q, qd (commanded), qvel (measured),
        position, quat, reference, e_pos, e_ori, manipulability, cond, mode, goal, law,
        resolver, qp, safety, loop and events."""
        self._stream.subscribe(callback)

    def states(self, timeout: float = 5.0, count: int | None = None) -> Iterator[dict]:
        """Iterate over the published states; stops after ``count`` of them or when none
        arrives for ``timeout`` seconds."""
        return self._stream.states(timeout, count)

    def wait(self, goal: int, timeout: float = 60.0) -> dict:
        """Block until goal ``goal`` ends; its outcome (``status`` reached or done).

        Raises:
            GoalFailed: It failed or was preempted (the reason), or ``timeout`` passed.
        """
        deadline = time.monotonic() + timeout
        for state in self.states(timeout=min(timeout, 5.0)):
            g = state.get("goal")
            if g and g.get("id") == goal and g.get("status") != "active":
                if g["status"] in ("reached", "done"):
                    return g
                raise GoalFailed(f"goal {goal} {g['status']}: {g.get('reason', '')}".strip())
            if time.monotonic() > deadline:
                break
        raise GoalFailed(f"goal {goal}: no outcome within {timeout:g} s")

    def _goal(self, kind: str, payload: dict, wait: bool, timeout: float | None) -> dict:
        if wait:
            self._stream.open()
        reply = self.request(kind, payload)
        if wait:
            limit = timeout if timeout is not None else reply.get("duration", 10.0) + 30.0
            reply["outcome"] = self.wait(reply["goal"], limit)
        return reply

    def list_services(self, timeout: float = 1.0) -> list[str]:
        """The running services this client can reach."""
        found = set()
        for reply in self.session.liveliness().get("qpik/*/alive", timeout=timeout):
            if reply.ok is not None:
                found.add(str(reply.ok.key_expr).split("/")[1])
        return sorted(found)
