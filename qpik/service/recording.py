"""What a service did, recorded as a batch run is (``steps.csv``, ``summary.json``,
``run.rrd``), appended in chunks: the loop fills one preallocated chunk while a writer
thread appends the other, so a killed service loses at most the chunk it was filling and
the loop never waits on a file."""

from __future__ import annotations

import csv
import json
import queue
import threading
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from qpik.errors import ConfigError
from qpik.record.results import Results
from qpik.record.steplog import StepLog
from qpik.reference import Reference
from qpik.run.safety import SafetyRecord
from qpik.sinks.files import json_safe, step_table

if TYPE_CHECKING:
    from qpik.service.server import Service

__all__ = ["ServiceRecorder"]

#: The ``mode`` column's names (the driver's modes).
MODES = ["hold", "joints", "pose", "twist", "task", "stop", "estop", "robot_stale", "overrun"]


class _Chunk:
    def __init__(self, steps: int, n: int, safety: bool) -> None:
        self.log = StepLog(steps, n)
        self.log.safety = SafetyRecord.empty(steps) if safety else None
        self.ref = np.zeros((steps, 13))  # position, quat, twist [m, -, m/s, rad/s]
        self.ref[:, 3] = 1.0
        self.mode = np.zeros(steps, dtype=np.int64)
        self.start = 0  # the step of row 0
        self.rows = 0
        self.busy = threading.Event()  # with the writer


class ServiceRecorder:
    """Chunked recording of a service's steps into ``folder``.

    Args:
        folder: Created if missing; a folder holding files other than a qpik recording's
            is refused.
        service: The service (its robot, stepper and driver).
        chunk: Steps per chunk.

    Raises:
        ConfigError: The folder cannot be used.
    """

    def __init__(self, folder: str | Path, service: Service, chunk: int = 1000) -> None:
        self.folder = Path(folder)
        ours = {"steps.csv", "summary.json", "summary.json.tmp", "run.rrd"}
        if self.folder.exists():
            if not self.folder.is_dir():
                raise ConfigError(f"service.record: {folder} is a file, not a folder")
            foreign = [p.name for p in self.folder.iterdir() if p.name not in ours]
            if foreign:
                raise ConfigError(
                    f"service.record: {folder} holds other files ({', '.join(sorted(foreign)[:3])}); "
                    "give an empty or a new folder"
                )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            for name in ours:
                (self.folder / name).unlink(missing_ok=True)
        except OSError as exc:
            raise ConfigError(f"service.record: {folder}: {exc.strerror}") from None
        self.service = service
        self.robot = service.checker  # the writer's robot (joint names, model)
        n = service.robot.n
        safety = service.stepper.safety is not None
        self._chunks = [_Chunk(chunk, n, safety), _Chunk(chunk, n, safety)]
        self._active = 0
        self.dropped = 0  # chunks the writer could not take in time
        self.rows_written = 0
        self._header_done = False
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._rec = None
        self._thread = threading.Thread(target=self._writer, name="qpik-recorder", daemon=True)
        self._thread.start()
        self._attach(self._chunks[0], 0)

    def _attach(self, c: _Chunk, start: int) -> None:
        st = self.service.stepper
        c.start, c.rows = start, 0
        st.log = c.log
        st.log_offset = start
        c.log.diagnostics = None  # the resolver may change at run time

    def record(self, k: int) -> None:
        """After step ``k``: its reference and mode; a full chunk goes to the writer."""
        c = self._chunks[self._active]
        i = k - c.start
        d = self.service.driver
        ref = c.ref[i]
        if d.mode in ("pose", "task") and d._ref is not None:
            j = min(k - d._k0, len(d._ref) - 1)
            ref[:3], ref[3:7], ref[7:] = d._ref.position[j], d._ref.quat[j], d._ref.twist[j]
        elif d.mode == "twist":
            ref[:3], ref[3:7], ref[7:] = d.target.position, d.target.quat, d.target.twist
        else:  # no task-space reference: the tool's own pose
            ref[:3], ref[3:7], ref[7:] = c.log.position[i], c.log.quat[i], 0.0
        c.mode[i] = MODES.index(d.mode) if d.mode in MODES else 0
        c.rows = i + 1
        if c.rows == len(c.mode):
            other = self._chunks[1 - self._active]
            c.busy.set()
            self._queue.put(c)
            if other.busy.is_set():  # the writer is behind: this chunk is lost
                self.dropped += 1
                other = c = _Chunk(len(c.mode), self.robot.n, c.log.safety is not None)
                self._chunks[1 - self._active] = other
            self._active = 1 - self._active
            self._attach(other, k + 1)

    def close(self, summary: dict) -> None:
        """Write the chunk being filled and the summary; wait for the writer."""
        c = self._chunks[self._active]
        if c.rows:
            c.busy.set()
            self._queue.put(c)
        self._queue.put(None)
        self._thread.join(timeout=30.0)
        self._write_summary(summary)

    def _writer(self) -> None:
        while True:
            c = self._queue.get()
            if c is None:
                break
            try:
                self._write(c)
            finally:
                c.busy.clear()
            self._write_summary(self.service.summary())

    def _results(self, c: _Chunk) -> Results:
        n, log, ref = c.rows, c.log, c.ref[: c.rows]
        dt = self.service.dt
        reference = Reference(dt, ref[:, :3], ref[:, 3:7], ref[:, 7:10], ref[:, 10:])
        safety = None
        if log.safety is not None:
            s = log.safety
            safety = SafetyRecord(s.status[:n].copy(), s.scale[:n].copy(), s.cond[:n].copy())
        return Results(
            robot=self.robot,
            reference=reference,
            q=log.q[:n].copy(),
            qd=log.qd[:n].copy(),
            position=log.position[:n].copy(),
            quat=log.quat[:n].copy(),
            law_error=log.law_error[:n].copy(),
            jacobian=log.jacobian[:n].copy(),
            step_us=log.step_ns[:n] / 1e3,
            q_final=log.q[n - 1].copy(),
            meta={},
            safety=safety,
        )

    def _write(self, c: _Chunk) -> None:
        results = self._results(c)
        header, cols = step_table(results)
        cols[0] = c.start + np.arange(c.rows)
        cols[1] = cols[0] * self.service.dt
        header.append("mode")
        cols.append(np.array([MODES[i] for i in c.mode[: c.rows]]))
        text = [
            x.astype(str) if x.dtype.kind in "iuU" else list(map(repr, x.tolist())) for x in cols
        ]
        with (self.folder / "steps.csv").open("a", newline="") as f:
            writer = csv.writer(f)
            if not self._header_done:
                writer.writerow(header)
                self._header_done = True
            writer.writerows(zip(*text, strict=True))
        self.rows_written += c.rows
        self._log_rerun(results, c.start)

    def _log_rerun(self, results: Results, start: int) -> None:
        import rerun as rr

        from qpik.sinks.rerun import _log_run

        first = self._rec is None
        if first:
            self._rec = rr.RecordingStream("qpik")
            self._rec.save(self.folder / "run.rrd")
        _log_run(
            self._rec, self.service.name, results, 0, False, False, offset=start, statics=first
        )
        self._rec.flush()

    def _write_summary(self, summary: dict) -> None:
        s = dict(summary, steps_recorded=self.rows_written, chunks_dropped=self.dropped)
        tmp = self.folder / "summary.json.tmp"
        tmp.write_text(json.dumps(json_safe(s), indent=2, allow_nan=False) + "\n")
        tmp.replace(self.folder / "summary.json")
