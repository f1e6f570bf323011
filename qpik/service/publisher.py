"""The service's io process: it reads the loop's step ring (:mod:`qpik.service.ring`),
formats the state stream and writes the recording, so that none of that work competes
with the control loop for its interpreter. The loop process only forwards the formatted
states to Zenoh (one call each) and answers ``status`` with the latest one.

Messages from the loop (a pipe, only when something changes): ``("reason", text)``,
``("event", {event, message})``, ``("controller", law, resolver)``, ``("summary", dict)``.
Back to the loop: one JSON state per ``bytes`` message, ``b""`` when it is done.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import struct
import sys
import time
from collections import deque
from typing import Any

import numpy as np

from qpik.model.rotations import quat_angle
from qpik.resolvers.qp.status import STATUS_NAMES
from qpik.run.safety import SAFETY_NAMES
from qpik.service.ring import StepRing
from qpik.service.transport import dumps

__all__ = ["GOAL_STATUS", "MODES", "Channel", "StateFormatter", "run"]

#: Mode and goal-status codes in the ring.
MODES = ["hold", "joints", "pose", "twist", "task", "stop", "estop", "robot_stale", "overrun"]
GOAL_STATUS = ["active", "reached", "done", "failed", "preempted"]
GOAL_KINDS = ["move", "task", "joints"]


class Channel:
    """Length-prefixed frames on a pair of pipe descriptors (the io process is started
    with ``python -m qpik.service.publisher``, so it never re-imports a user's script)."""

    def __init__(self, read_fd: int | None, write_fd: int | None) -> None:
        self.r = None if read_fd is None else os.fdopen(read_fd, "rb", buffering=0)
        self.w = None if write_fd is None else os.fdopen(write_fd, "wb", buffering=0)

    def send_bytes(self, data: bytes) -> None:
        self.w.write(struct.pack("<I", len(data)) + data)  # type: ignore[union-attr]

    def send(self, obj: Any) -> None:
        self.send_bytes(json.dumps(obj).encode())

    def _read(self, n: int) -> bytes:
        out = b""
        while len(out) < n:
            chunk = self.r.read(n - len(out))  # type: ignore[union-attr]
            if not chunk:
                raise EOFError
            out += chunk
        return out

    def recv_bytes(self) -> bytes:
        (n,) = struct.unpack("<I", self._read(4))
        return self._read(n)

    def recv(self) -> Any:
        return json.loads(self.recv_bytes())

    def poll(self, timeout: float = 0.0) -> bool:
        return bool(select.select([self.r], [], [], timeout)[0])

    def close(self) -> None:
        for f in (self.r, self.w):
            if f is not None:
                f.close()


class StateFormatter:
    """Ring rows to state dicts (the fields of :class:`qpik.service.api.StateMsg`)."""

    def __init__(self, ring: StepRing, service: str, remote: bool) -> None:
        self.ring, self.service, self.remote = ring, service, remote
        self.c = {k: v for k, v in ring.cols.items()}
        self.reason = ""
        self.events: deque[dict] = deque(maxlen=5)
        self.goal_reasons: dict[int, str] = {}
        self.goal_kinds: dict[int, str] = {}
        self.law, self.resolver = "", ""
        self.robot: dict | None = None

    def message(self, msg: tuple) -> None:
        kind = msg[0]
        if kind == "reason":
            self.reason = msg[1]
        elif kind == "event":
            self.events.append(msg[1])
        elif kind == "goal":
            msg = tuple(msg)
            _, gid, gkind, reason = msg
            self.goal_kinds[gid] = gkind
            if reason:
                self.goal_reasons[gid] = reason
        elif kind == "controller":
            self.law, self.resolver = msg[1], msg[2]
        elif kind == "robot":
            self.robot = msg[1]

    def state(self, row: np.ndarray) -> dict:
        def v(name: str):
            a, b = self.c[name]
            return row[a] if b - a == 1 else row[a:b]

        position, quat = v("position"), v("quat")
        n = self.ring.layout.n
        J = v("jacobian").reshape(6, n)
        s = np.linalg.svd(J, compute_uv=False)
        state: dict[str, Any] = {
            "service": self.service,
            "k": int(v("k")),
            "t": float(v("t")),
            "q": v("q").tolist(),
            "qd": v("qd").tolist(),
            "qvel": v("qvel").tolist(),
            "position": position.tolist(),
            "quat": quat.tolist(),
            "reference": None,
            "e_pos": None,
            "e_ori": None,
            "manipulability": float(np.prod(s)),
            "cond": float(s[0] / s[-1]) if s[-1] > 0 else None,
            "mode": MODES[int(v("mode"))],
            "reason": self.reason,
            "goal": None,
            "law": self.law,
            "resolver": self.resolver,
            "qp": None,
            "safety": None,
            "loop": {
                "steps": int(self.ring.get("steps")),
                "late": int(self.ring.get("late")),
                "overruns": int(self.ring.get("overruns")),
                "skipped": int(self.ring.get("skipped")),
            },
            "events": list(self.events),
            "robot": self.robot if self.remote else None,
        }
        if v("has_ref") > 0:
            ref = v("ref")
            state["reference"] = {"position": ref[:3].tolist(), "quat": ref[3:7].tolist()}
            state["e_pos"] = float(np.linalg.norm(ref[:3] - position))
            state["e_ori"] = float(quat_angle(ref[3:7], quat))
        gid = int(v("goal_id"))
        if gid >= 0:
            g: dict[str, Any] = {
                "id": gid,
                "kind": self.goal_kinds.get(gid, ""),
                "status": GOAL_STATUS[int(v("goal_status"))],
            }
            if gid in self.goal_reasons:
                g["reason"] = self.goal_reasons[gid]
            e_pos = float(v("goal_e_pos"))
            if not math.isnan(e_pos):
                g["e_pos"], g["e_ori"] = e_pos, float(v("goal_e_ori"))
            state["goal"] = g
        qp = int(v("qp_status"))
        if qp >= 0:
            state["qp"] = {"status": STATUS_NAMES[qp], "n_active": int(v("qp_n_active"))}
        safety = int(v("safety"))
        if safety >= 0:
            state["safety"] = SAFETY_NAMES[safety]
        return state


def run(cfg: dict, rx: Channel, tx: Channel) -> None:
    """The io process's main: until the loop is done and every row is read."""
    ring = StepRing(cfg["n"], cfg["size"], cfg["ring"])
    fmt = StateFormatter(ring, cfg["service"], cfg["remote"])
    recorder = None
    if cfg.get("record"):
        from qpik.service.recording import RowRecorder

        recorder = RowRecorder(cfg["record"], cfg["task"], cfg["base_dir"], ring, cfg["dt"])
    every = cfg["every"]
    summary: dict = {}
    last = -1
    orphan = False
    tx.send_bytes(b"ready")
    try:
        while True:
            try:
                while rx.poll():
                    msg = rx.recv()
                    if msg[0] == "summary":
                        summary = msg[1]
                    else:
                        fmt.message(msg)
            except EOFError:  # the loop process is gone (killed): keep what was recorded
                orphan = True
                ring.set("done", 1)
            head = int(ring.get("head"))
            done = ring.get("done") > 0
            if head > last:
                first = max(last + 1, head - ring.size + 1)
                ks = np.arange(first, head + 1)
                rows = ring.rows[ks % ring.size].copy()  # a copy before the loop wraps
                if recorder is not None:
                    recorder.add(rows, dropped=first - last - 1)
                for i in np.flatnonzero(ks % every == 0):
                    tx.send_bytes(dumps(fmt.state(rows[i])))
                last = head
                last_row = rows[-1]
            if done and int(ring.get("head")) == last:
                while not orphan and rx.poll():
                    try:
                        msg = rx.recv()
                    except EOFError:
                        break
                    if msg[0] == "summary":
                        summary = msg[1]
                    else:
                        fmt.message(msg)
                if last >= 0:
                    final = fmt.state(last_row)
                    final["final"] = True
                    tx.send_bytes(dumps(final))
                break
            time.sleep(0.002)
    finally:
        if recorder is not None:
            recorder.close(summary)
        with contextlib.suppress(OSError):
            tx.send_bytes(b"")
        if orphan:  # nobody else will remove the segment
            with contextlib.suppress(Exception):
                ring.shm.unlink()
        ring.close()


def main() -> None:
    """``python -m qpik.service.publisher READ_FD WRITE_FD``: the config is the first frame."""
    import contextlib
    import signal

    # Signals are the loop process's business: this one ends when the loop is done (or
    # its pipe closes), after the recording is written.
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    rx = Channel(int(sys.argv[1]), None)
    tx = Channel(None, int(sys.argv[2]))
    with contextlib.suppress(EOFError, BrokenPipeError):
        run(rx.recv(), rx, tx)


if __name__ == "__main__":
    main()
