"""What a Franka's link reports: the states read and missed, the commands' peaks as sent
and as received, late and dropped commands, the success rate's latched warning, the
batch run's summary, and when late commands must make the loop brake and hold
(:class:`FrankaReport`, a part of :class:`~qpik.run.franka.FrankaPlant`), and the peaks of
the commands as sent (:func:`sent_peaks`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from qpik._jit import kernel
from qpik.run.franka_received import ReceivedLog

__all__ = ["BRAKE_RUN", "WARN_RATE", "FrankaReport", "sent_peaks"]

#: Late commands (libfranka's documentation: a robot that gets no command for 20 ticks in
#: a row stops with ``communication_constraints_violation``; its communication test calls a
#: success rate under 0.95 "many packets lost", under 0.90 "not sufficient for FCI").
#: Under WARN_RATE of the last 100 on time the state carries a latched warning; BRAKE_RUN
#: ticks in a row without one on time, half the robot's 20, brake and hold (on a real arm:
#: ``robot.realtime`` enforce; a simulator has no such stop, and its stalls are the
#: machine's: there they are only counted, ``longest_late_run``).
WARN_RATE, BRAKE_RUN = 0.95, 10


class FrankaReport:
    """The reports of :class:`~qpik.run.franka.FrankaPlant` (the attributes below are the
    plant's)."""

    address: str
    states: int
    missed: int
    longest_miss: int
    overshoot: float
    realtime_config: str
    received: ReceivedLog
    O_T_EE: np.ndarray
    _peak: np.ndarray
    _warned: str | None
    _ctrl: Any

    @property
    def peak(self) -> dict[str, float]:
        """The largest velocity, acceleration and jerk of the commands sent by this plant,
        each as a fraction of the model's limit, by finite differences of consecutive
        commands (what the robot *received* is :attr:`received`'s)."""
        v, a, j = (float(x) for x in self._peak)
        return {"velocity": v, "acceleration": a, "jerk": j}

    @property
    def controlling(self) -> bool:
        """Whether joint velocity control is running (False after a fault)."""
        return self._ctrl is not None

    def link_status(self) -> dict[str, Any]:
        """The link's counts and peaks: states read and missed, the commands' peaks as
        sent (``peak``) and as received, late and dropped commands, the success rate and,
        latched, a warning once it fell under :data:`WARN_RATE`."""
        out: dict[str, Any] = {
            "states": self.states,
            "missed": self.missed,
            "controlling": self.controlling,
            "peak": self.peak,
            **self.received.report(),
            "overshoot": self.overshoot,
        }
        if self._warned:
            out["warning"] = self._warned
        return out

    def run_summary(self) -> dict[str, Any]:
        """What a batch run's summary.json says of the arm (``plant``)."""
        return {
            "address": self.address,
            "states": self.states,
            "missed": self.missed,
            "longest_miss": self.longest_miss,  # the most states missed in a row
            "final_O_T_EE": self.O_T_EE.tolist(),  # the robot's own tool pose at the end
            "command_peak": self.peak,  # of each limit: velocity, acceleration, jerk, as sent
            **{k: v for k, v in self.link_status().items() if k not in ("peak", "controlling")},
        }

    @property
    def late_alarm(self) -> str | None:
        """Why the loop must brake and hold now, before the robot's own reflex:
        :data:`BRAKE_RUN` ticks in a row without a command on time, on a real arm
        (``realtime`` enforce; None: not)."""
        run = self.received.late_run
        if run < BRAKE_RUN or self.realtime_config != "enforce":
            return None
        return (
            f"{run} ticks in a row without a command on time (the robot stops at 20): give "
            "the loop a real-time kernel and a core of its own"
        )


@kernel
def sent_peaks(
    cmd: np.ndarray,
    last: np.ndarray,
    a: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    j_max: np.ndarray,
    dt: float,
    peak: np.ndarray,
) -> None:
    """``peak`` = the largest (velocity, acceleration, jerk) sent so far, each as a fraction
    of its limit, with ``cmd``: its acceleration from the command before it (``last``, whose
    acceleration is ``a``); ``last`` and ``a`` advanced to ``cmd``, in place."""
    for i in range(cmd.shape[0]):
        a_new = (cmd[i] - last[i]) / dt
        peak[0] = max(peak[0], abs(cmd[i]) / v_max[i])
        peak[1] = max(peak[1], abs(a_new) / a_max[i])
        peak[2] = max(peak[2], abs(a_new - a[i]) / (dt * j_max[i]))
        a[i] = a_new
        last[i] = cmd[i]
