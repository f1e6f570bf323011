"""A ``configure`` in the loop: the new controller built in pieces between steps, so that
no deadline is missed for it."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from typing import Any

import numpy as np

from qpik.build import controller_pieces
from qpik.run.controller_like import warm_up_steps

__all__ = ["Building", "configure_in_pieces"]


class Building:
    """A configure in the driver's inbox, at its place among the requests, while the loop
    builds its controller: the driver applies the requests before it and waits at it
    (only the loop's own alarms go past), then hands the new controller over
    (:class:`~qpik.service.wire.messages.NewController`) or answers the failure.

    Attributes:
        bumpless: [s] the transfer's time constant (None: the last one).
        controller: The built controller (None until built).
        failure: Why the build failed (None: it did not).
    """

    __slots__ = ("bumpless", "controller", "failure")

    def __init__(self, bumpless: float | None) -> None:
        self.bumpless = bumpless
        self.controller: Any = None
        self.failure: str | None = None

    @property
    def done(self) -> bool:
        """Built, or failed."""
        return self.controller is not None or self.failure is not None


def configure_in_pieces(
    task: Any,
    driver: Any,
    dt: float,
    q: np.ndarray | None,
    building: Building,
) -> Iterator[None]:
    """A configured controller for ``driver`` built in pieces, one per ``next``, which the
    loop takes after each step in the time left before the next deadline (the law; the
    resolver or the stack; three warm-up steps from the joints ``q`` [rad], each well
    under a period), by the builder the service process checked it with
    (:func:`~qpik.build.controller_pieces`): a stack stays a stack. ``building`` holds
    the configure's place in the driver's inbox, so the requests after it wait for it and
    keep their order; the controller is put there when built.

    The new controller shares the loop's robot (a configure changes the law and the
    resolver, never the model): nothing is loaded, the stepper, safety filter and
    collision monitor keep reading the same robot. The service process built the same
    controller on its own robot before it replied, so a failure here is not expected; if
    one comes, the old controller stays, an ``error`` event says why and the request's
    outcome is that refusal (``building.failure``).
    """
    robot = driver.controller.robot
    try:
        controller = yield from controller_pieces(task, robot, dt)
        yield
        yield from warm_up_steps(controller, robot.q_home() if q is None else q)
    except Exception as exc:  # reported, the loop goes on
        why = f"configure failed: {type(exc).__name__}: {exc}"
        driver.event("error", why)
        building.failure = why
        return
    building.controller = controller
    gc.freeze()  # the new controller's objects too (an O(1) move, no collection)
