"""The faults an outside tester found in qpik serve and its command line, each as a user
meets it: real processes on loopback ports chosen free, every wait bounded, every process
killed by the fixtures; the loop's own recording (steps.csv) is read, not the wall clock."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from servicekit import endpoint, free_port, serve, wait_until

from qpik.model.rotations import quat_angle, quat_mul

DT = 0.001  # [s] the shipped service's period


def _rz(angle: float) -> np.ndarray:
    """The unit quaternion of a rotation by ``angle`` [rad] about the world z axis."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def _rows(rec: Path) -> list[dict]:
    return list(csv.DictReader((rec / "steps.csv").open()))


def _col(rows: list[dict], prefix: str) -> np.ndarray:
    names = [c for c in rows[0] if c.startswith(prefix)]
    return np.array([[float(r[c]) for c in names] for r in rows])


def test_a_move_starts_from_the_orientation_the_tool_has(launch, clients, tmp_path):
    """A move's reference starts at the tool's pose and turns along its profile: no jump
    to the goal at the first step (the start orientation was a buffer the reachability IK
    overwrote), a duration from the real angle, an orientation kept when none is given,
    and no command step from rest with DLS."""
    rec = tmp_path / "rec"
    proc, port = serve(launch, "--plant", "kinematic", "--record", str(rec))
    arm = clients(port, timeout=5.0)
    s = arm.status()
    p0, q0 = np.array(s["position"]), np.array(s["quat"])
    arm.move_to(p0, quat=quat_mul(_rz(0.4), q0), duration=2.0, wait=True)
    back = arm.move_to(p0, quat=q0)  # 0.4 rad at the default 0.5 rad/s
    assert back["duration"] == pytest.approx(0.8, abs=1e-3)  # [s] (it said 0.1)
    arm.wait(back["goal"])
    before = np.array(arm.status()["quat"])
    arm.move_to(p0 + [0.1, 0.1, 0.05], duration=1.0, wait=True)  # no orientation given
    arm.configure(resolver={"name": "dls", "damping": 0.05})
    wait_until(lambda: arm.status()["resolver"] == "dls", 10.0)
    arm.move_to(p0, duration=1.0, wait=True)
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0
    rows = _rows(rec)
    tool = np.array([[float(r[c]) for c in ("qw", "qx", "qy", "qz")] for r in rows])
    ref = np.array([[float(r[c]) for c in ("qw_ref", "qx_ref", "qy_ref", "qz_ref")] for r in rows])
    twist = np.array(
        [
            [float(r[c]) for c in ("vx_ref", "vy_ref", "vz_ref", "wx_ref", "wy_ref", "wz_ref")]
            for r in rows
        ]
    )
    e_ori = np.array([float(r["e_ori"]) for r in rows])
    qd = _col(rows, "qd_")
    # A move's profile starts at rest: its first step is where the reference starts moving.
    going = np.linalg.norm(twist, axis=1) > 0
    moves = [i - 1 for i in range(1, len(rows)) if going[i] and not going[i - 1]]
    assert len(moves) == 4, moves
    first = moves[0]
    assert quat_angle(ref[first], tool[first]) < 1e-6  # [rad] the reference starts here
    assert np.max(e_ori[first : moves[1]]) < 0.01  # [rad] (it was 0.32)
    # The orientation held through the move that gave none (it turned 3.7e-3 rad).
    turned = max(quat_angle(before, tool[i]) for i in range(moves[2], moves[3]))
    assert turned < 1e-3, turned
    # Every move starts from rest without a step (DLS's first command was 0.094 rad/s).
    for i in moves:
        assert np.max(np.abs(qd[i : i + 2])) < 1e-2, (i, qd[i : i + 2])


def test_configure_keeps_the_acceleration_window_around_the_command_sent(launch, clients, tmp_path):
    """A configure back to the QP while the arm moves: its 10 rad/s^2 window is around
    the command actually sent, so no step changes any joint's command by more than
    a_max dt (the QP restarted from zero: 0.1066 -> 0.0100 rad/s in one step)."""
    rec = tmp_path / "rec"
    proc, port = serve(launch, "--plant", "kinematic", "--record", str(rec))
    arm = clients(port, timeout=5.0)
    s = arm.status()
    goal = arm.move_to(np.array(s["position"]) + [0.25, 0.2, 0.1], duration=6.0)["goal"]
    wait_until(lambda: np.max(np.abs(arm.status()["qd"])) > 0.02, 10.0)
    arm.configure(resolver={"name": "dls", "damping": 0.05})
    wait_until(lambda: arm.status()["resolver"] == "dls", 10.0)
    arm.configure(resolver={"name": "qp", "solver": "daqp"}, bumpless=0.0)
    wait_until(lambda: arm.status()["resolver"] == "qp", 10.0)
    arm.wait(goal, timeout=60.0)
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0
    rows = _rows(rec)
    resolver = [r["resolver"] for r in rows]
    back = next(i for i in range(1, len(rows)) if resolver[i] == "qp" != resolver[i - 1])
    qd = _col(rows, "qd_")
    assert np.max(np.abs(qd[back - 1])) > 0.01  # the switch came while the arm moved
    steps = np.abs(np.diff(qd[back - 1 :], axis=0))  # [rad/s] per step, QP from here on
    assert np.max(steps) <= 10.0 * DT + 1e-9, np.max(steps)


def test_sigterm_at_rest_means_the_measured_joints_are_still(launch, clients, tmp_path):
    """On the physics plant, SIGTERM mid-move: the service says "at rest" only once every
    measured joint speed is under 1e-3 rad/s; summary.json says so with the speed, and the
    recording's last steps do not move."""
    rec = tmp_path / "rec"
    proc, port = serve(launch, "--record", str(rec))  # the shipped service: physics
    arm = clients(port, timeout=5.0)
    s = arm.status()
    arm.move_to(np.array(s["position"]) + [0.1, 0.1, 0.0], duration=3.0)
    wait_until(lambda: np.max(np.abs(arm.status()["qd"])) > 0.05, 10.0)
    proc.signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 0
    assert "stopped (at rest)" in proc.output
    summary = json.loads((rec / "summary.json").read_text())
    assert summary["at_rest"] is True and summary["final_qvel_max"] < 1e-3
    q = _col(_rows(rec), "q_")
    assert np.max(np.abs(q[-1] - q[-2])) / DT < 1e-3  # [rad/s] from the recorded joints


def _cli(*args: str, env: dict | None = None, timeout: float = 120.0):
    return subprocess.run(
        [sys.executable, "-m", "qpik", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


NOBODY = endpoint(free_port())  # nothing listens there


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["client", "status", "--timeout", "-1"], "timeout: a finite positive number"),
        (["client", "status", "--timeout", "inf"], "timeout: a finite positive number"),
        (["client", "status", "--timeout", "nan"], "timeout: a finite positive number"),
        (["client", "status", "--timeout", "0"], "timeout: a finite positive number"),
        (["client", "status", "--user", "op"], "user and password go together"),
        (["robot-sim", "--user", "op"], "user and password go together"),
        (["client", "status", "-s", "*"], "service: '*' is not a service name"),
        (["client", "status", "--connect", "bogus"], "connect: 'bogus' is not a Zenoh endpoint"),
        (["client", "status", "--connect", "tcp/127.0.0.1:99999"], "port 99999 is not in 0..65535"),
        (["router", "--listen", "tcp/127.0.0.1:99999"], "listen: 'tcp/127.0.0.1:99999'"),
        (["client", "watch", "--seconds", "nan"], "--seconds: a finite positive number"),
        (
            ["client", "move", "0.5 0 1.1", "--duration", "nan", "--connect", NOBODY],
            "move.duration: nan is not a finite number",
        ),
        (
            ["client", "configure", "--damping", "nan", "--connect", NOBODY],
            "configure.resolver.damping: nan is not a finite number",
        ),
        (
            [
                "serve",
                "--plant",
                "kinematic",
                "--listen",
                NOBODY,
                "--rerun",
                f"rerun+http://127.0.0.1:{free_port()}/proxy",
            ],
            "service.rerun: no Rerun viewer",
        ),
    ],
)
def test_bad_flags_are_one_line_that_names_them(args, expected):
    """Each bad flag value: exit 2, one error line naming the flag or field, no
    traceback; nothing is sent (a NaN is not turned into JSON null, which the service
    would read as its default)."""
    done = _cli(*args)
    assert done.returncode == 2, done.stdout + done.stderr
    assert expected in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_watching_a_service_that_is_not_there_is_an_error():
    """qpik client watch of a name nobody serves: exit 1 and one line, not silence."""
    done = _cli("client", "watch", "-s", "nobody", "--seconds", "0.5", "--connect", NOBODY)
    assert done.returncode == 1 and "no state from service 'nobody'" in done.stderr


def test_help_shows_units_and_the_defaults_in_use():
    """The help keeps its units in brackets (not eaten as markup) and states the defaults
    each command uses: the router listens on 7446, robot-sim listens nowhere."""

    def text(*args: str) -> str:
        return " ".join(_cli(*args, "--help").stdout.split())  # the help's lines joined

    assert "[s] stop when none arrives" in text("client", "watch")
    assert "default tcp/127.0.0.1:7446" in text("router")
    sim = text("robot-sim")
    assert "listen on (repeat; default: none)" in sim and "default tcp/127.0.0.1:7447" in sim


def test_credentials_never_touch_the_disk(launch, clients, tmp_path, monkeypatch):
    """qpik serve and qpik router with a user and password: nothing with them is written
    to the temporary folder (Zenoh reads them from an in-memory file), and a client with
    them is served while one without is not."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    proc, port = serve(launch, "--plant", "kinematic", "--user", "op", "--password", "s3cret")
    router = launch(
        "router",
        "--listen",
        endpoint(free_port()),
        "--user",
        "op",
        "--password",
        "s3cret",
        ready="router listening",
    )
    assert clients(port, user="op", password="s3cret").status()["mode"] == "hold"
    written = [p for p in tmp_path.rglob("*") if p.is_file() and "s3cret" in p.read_text("latin-1")]
    assert written == [] and not list(tmp_path.glob("qpik-auth*"))
    for p in (proc, router):
        p.signal(signal.SIGTERM)
        assert p.wait(timeout=60) == 0
    assert not list(tmp_path.glob("qpik-auth*"))


def test_a_service_file_that_cannot_run_is_refused_before_anything_opens(tmp_path):
    """A file the loop process would refuse (a deceleration per joint of the wrong size, a
    switching script): one line, exit 2, no shared memory left in /dev/shm that no process
    holds, and no loop process of this test's left (qpik serve starts it before it reads
    the file). (Other tests' services may run beside this one on the machine, and start
    and end meanwhile: the loop processes counted are those carrying this test's tag in
    their environment, and a file some other process held while this test ran is
    theirs.)"""
    shm = Path("/dev/shm")
    before = set(shm.iterdir())
    tag = {"QPIK_TEST_TAG": f"refused-{os.getpid()}"}
    others = _OthersShm(tag["QPIK_TEST_TAG"])
    others.start()
    try:
        for extra, field in (
            ("  deceleration: [1.0, 2.0]\n", "service.deceleration"),
            ("", "simulation.script"),
        ):
            text = (Path(__file__).resolve().parents[2] / "services" / "ur10.yaml").read_text()
            if field == "simulation.script":
                text = text.replace(
                    "simulation:\n",
                    "simulation:\n  script:\n    duration: 1.0\n    controllers: [{name: a, type: ik}]\n"
                    "    switches: [{at: 0.0, start: [a]}]\n",
                )
            (tmp_path / "bad.yaml").write_text(text + extra)
            done = _cli(
                "serve", str(tmp_path / "bad.yaml"), "--listen", endpoint(free_port()), env=tag
            )
            assert done.returncode == 2, done.stdout + done.stderr
            assert field in done.stderr and len(done.stderr.strip().splitlines()) == 1
            # the loop process qpik serve starts first is gone with it, not left importing
            assert not _loop_processes(tag["QPIK_TEST_TAG"])
    finally:
        others.stop()  # (the watcher ends with the test, also when it fails)
    assert not _unheld(set(shm.iterdir()) - before - others.seen)


def _processes() -> list[Path]:
    return [entry for entry in Path("/proc").iterdir() if entry.name.isdigit()]


def _loop_processes(tag: str) -> set[int]:
    """The pids of the running ``python -m qpik.service.loop`` processes whose environment
    holds ``QPIK_TEST_TAG=tag`` (Linux /proc)."""
    out = set()
    for entry in _processes():
        try:
            cmd = (entry / "cmdline").read_bytes()
            if b"qpik.service.loop" in cmd and f"QPIK_TEST_TAG={tag}".encode() in (
                entry / "environ"
            ).read_bytes().split(b"\0"):
                out.add(int(entry.name))
        except OSError:  # (gone meanwhile, or not ours to read)
            continue
    return out


def _held_by(entry: Path) -> set[str]:
    """The /dev/shm files process ``entry`` maps or holds open (empty: gone, or not ours)."""
    try:
        held = {
            line.split(maxsplit=5)[-1]
            for line in (entry / "maps").read_text().splitlines()
            if "/dev/shm/" in line
        }
        held.update(os.readlink(fd) for fd in (entry / "fd").iterdir())
    except OSError:
        return set()
    return {h for h in held if h.startswith("/dev/shm/")}


class _OthersShm(threading.Thread):
    """Polls every 20 ms, until :meth:`stop`, the /dev/shm files held by processes that do
    not carry ``QPIK_TEST_TAG=tag``: :attr:`seen` (a zenoh session holds its file for its
    whole life, seconds, so a poll sees it)."""

    def __init__(self, tag: str) -> None:
        super().__init__(daemon=True)
        self.mark = f"QPIK_TEST_TAG={tag}".encode()
        self.seen: set[Path] = set()
        self._done = threading.Event()

    def run(self) -> None:
        while not self._done.wait(0.02):
            for entry in _processes():
                held = _held_by(entry)
                try:
                    if not held or self.mark in (entry / "environ").read_bytes().split(b"\0"):
                        continue
                except OSError:
                    continue
                self.seen.update(Path(h) for h in held)

    def stop(self) -> None:
        self._done.set()
        self.join(10.0)


def _unheld(files: set[Path]) -> set[Path]:
    """Of the shared-memory ``files``, those that still exist and that no process maps or
    holds open: left behind (another test's service holds its own)."""
    held: set[str] = set()
    for entry in _processes():
        held |= _held_by(entry)
    return {f for f in files if f.exists() and str(f) not in held}
