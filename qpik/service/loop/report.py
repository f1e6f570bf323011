"""Each step's row of the shared ring, beside what the stepper wrote, and the reports the
service process needs when they change (the mode's reason, events, goals, the controller's
generation, the robot's link)."""

from __future__ import annotations

import math
from collections.abc import Callable

from qpik.run.plant import Measurement, PlantBase
from qpik.service.loop.driver import ServiceDriver
from qpik.service.wire import messages
from qpik.service.wire.ring import GOAL_STATUS, HEADER, MODES, StepRing

__all__ = ["StepReport"]

MODE_CODES = {m: i for i, m in enumerate(MODES)}
GOAL_CODES = {s: i for i, s in enumerate(GOAL_STATUS)}
H = {name: i for i, name in enumerate(HEADER)}
H_HEAD, H_LATE, H_OVERRUNS, H_SKIPPED = H["head"], H["late"], H["overruns"], H["skipped"]
H_STEPS, H_MAX_LATE = H["steps"], H["max_late_ns"]


class StepReport:
    """Writes step ``k``'s row into ``ring`` (a few stores) and sends, through ``send``,
    the strings that changed.

    Args:
        ring: The shared step ring. dt: Control period [s]. send: Posts a report to the
        service process.
    """

    def __init__(self, ring: StepRing, dt: float, send: Callable[[messages.Report], None]) -> None:
        self.ring, self.dt, self._send = ring, dt, send
        self._row_cols = {k: a for k, (a, _) in ring.cols.items()}
        self._sent_reason: object = None
        self._sent_events = 0
        self._sent_goal: object = None
        self._sent_controller: object = None
        self._generation = 0  # controllers so far: the ring's resolver column per step
        self._task_errors = self._row_cols["task_errors"] if ring.layout.tasks else None

    def write(
        self,
        k: int,
        driver: ServiceDriver,
        m: Measurement,
        plant: PlantBase,
        start: int,
        busy: int,
        lateness: int,
        late: int,
        overruns: int,
        skipped: int,
        max_late: int,
    ) -> None:
        """Step ``k``'s row of the ring beside what the stepper wrote (a few stores), and
        the strings the service process needs when they change."""
        d, c, ring = driver, self._row_cols, self.ring
        row = ring.rows[k % ring.size]
        row[c["k"]] = k
        row[c["t"]] = k * self.dt
        row[c["mode"]] = MODE_CODES.get(d.mode, 0)
        row[c["qvel"] : c["qvel"] + len(m.qvel)] = m.qvel
        g = d.goal
        if g is None:
            row[c["goal_id"]] = -1
        else:
            row[c["goal_id"]] = g.id
            row[c["goal_status"]] = GOAL_CODES[g.status]
            e = g.error
            row[c["goal_e_pos"]], row[c["goal_e_ori"]] = (math.nan, math.nan) if e is None else e
        row[c["has_ref"]] = d.reference_row(k, row[c["ref"] : c["ref"] + 13])
        res = d.controller.resolver
        if d.controller is not self._sent_controller:  # a new controller: its generation
            self._sent_controller = d.controller
            self._generation += 1
            self._send(messages.ControllerLabel(self._generation, d.controller.law.name, res.name))
        row[c["resolver"]] = self._generation  # which controller computed this step
        if d.problem() is not None and res.qp:
            row[c["qp_status"]] = int(res.status)
            row[c["qp_n_active"]] = res.n_active
        else:
            row[c["qp_status"]] = -1
        row[c["start_ns"]], row[c["busy_ns"]], row[c["late_ns"]] = start, busy, lateness
        if self._task_errors is not None:  # a stack: each task's two error norms
            at = self._task_errors
            for i, task in enumerate(getattr(d.controller, "tasks", ())):
                row[at + 2 * i], row[at + 2 * i + 1] = task.error_norms()
        # Strings, only on change (rare): the reason, events, goals, the controller.
        if d.reason is not self._sent_reason:
            self._sent_reason = d.reason
            self._send(messages.Reason(d.reason))
        if d.event_count != self._sent_events:
            for event in d.events[
                len(d.events) - min(d.event_count - self._sent_events, len(d.events)) :
            ]:
                self._send(messages.Event(event))
            self._sent_events = d.event_count
        if g is not None and (g.id, g.status) != self._sent_goal:
            self._sent_goal = (g.id, g.status)
            self._send(messages.GoalUpdate(g.id, g.kind, g.reason))
        if plant.remote and k % 100 == 0:
            self._send(messages.RobotLink({"max_gap_ms": plant.max_gap * 1e3, "stale": d.stale}))
        elif plant.paced and k % 100 == 0:  # a Franka: its states, those missed
            self._send(messages.RobotLink(plant.link_status()))
        header = ring.header
        header[H_LATE], header[H_OVERRUNS], header[H_SKIPPED] = late, overruns, skipped
        header[H_STEPS], header[H_MAX_LATE] = k + 1, max_late
        header[H_HEAD] = k  # last: the row is complete
