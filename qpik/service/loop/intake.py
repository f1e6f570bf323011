"""What the loop process takes in at a step boundary: the request frames from the service
process, each handed to the driver's one inbox as it came (a resume recovers the robot
first; a configure holds its place there while the loop builds it in pieces between
steps) (:class:`LoopIntake`, a part of :class:`~qpik.service.loop.process.Loop`)."""

from __future__ import annotations

import pickle
import threading
from collections import deque
from collections.abc import Iterator
from typing import Any

from qpik.errors import QpikError
from qpik.run.plant import PlantBase
from qpik.run.stepper import Stepper
from qpik.service.loop.configure import Building, configure_in_pieces
from qpik.service.loop.driver import ServiceDriver
from qpik.service.wire import messages

__all__ = ["LoopIntake"]


class LoopIntake:
    """The loop's intake (the attributes below are the loop's)."""

    dt: float
    cfg: Any
    driver: ServiceDriver
    stepper: Stepper
    plant: PlantBase
    _requests: Any
    #: The configures being built, the first one in progress (one after the other).
    _builds: deque[Iterator[None]]
    _stop: threading.Event

    @property
    def _build(self) -> Iterator[None] | None:
        """The configure being built now (None: none)."""
        return self._builds[0] if self._builds else None

    def _take_requests(self) -> None:
        """The request frames that came since the last step boundary, each :meth:`post`-ed
        in order; the service process gone (end of file): shut down."""
        if self._requests is None:
            return
        try:
            frames = self._requests.frames()
        except (EOFError, OSError):
            self._requests = None
            self.post(messages.Shutdown())
            return
        for frame in frames:
            rid, msg = pickle.loads(frame)
            self.post(msg, rid)

    def post(self, msg: messages.Request, rid: int = 0) -> None:
        """One validated request (see :meth:`qpik.service.server.service.Service.handle`);
        what becomes of it goes back as an :class:`~qpik.service.wire.messages.Outcome`
        when ``rid`` > 0."""
        d = self.driver
        match msg:
            case messages.Configure(task, bumpless):  # built in pieces after the next steps
                m = self.stepper.measurement
                building = Building(bumpless)
                d.post(building, rid)  # its place in the inbox: the requests after it wait
                q = None if m is None else m.q.copy()
                self._builds.append(configure_in_pieces(task, d, self.dt, q, building))
            case messages.Shutdown():
                self._stop.set()
            case messages.Resume() if self.plant.stale():
                why = (
                    f"resume: the robot is still silent (no state for over "
                    f"{self.cfg.robot_timeout:g} s); it stays in {d.mode}"
                )
                d.answer(rid, False, why)
            case messages.Resume() if self.plant.paced and not self.plant.controlling:
                try:  # the robot's error recovery first; still faulted: stay latched
                    self.plant.recover()
                except QpikError as exc:
                    why = f"resume: the robot did not recover: {exc}; it stays in {d.mode}"
                    d.event("error", why)
                    d.answer(rid, False, why)
                    return
                d.post(msg, rid)
            case _:  # goals, twist, jog, switch, hold, stop, estop, resume: as they came
                d.post(msg, rid)

    def _advance_build(self) -> None:
        """The configure's next piece (after a step, see :meth:`_configure`)."""
        if not self._builds:
            return
        try:
            next(self._builds[0])
        except StopIteration:
            self._builds.popleft()
