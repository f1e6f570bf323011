"""Helpers for the ROS 2 tests: DDS pinned to loopback, a domain of each test's own, and a
"ROS node" of the test's: taps that keep every raw sample a topic carries (decoded by
rosbags, an implementation of ROS 2's CDR independent of qpik's), and writers of bytes
rosbags encoded."""

from __future__ import annotations

import itertools
import os
import threading
import time
from typing import Any

import pytest

from qpik.ros2.dds import LOOPBACK_URI

__all__ = ["Tap", "decode", "encode", "next_domain", "ros2_env", "store", "wait_matched"]

_domains = itertools.count((os.getpid() * 7) % 50)


def next_domain() -> int:
    """A ROS domain of the caller's own: 50 for each pytest worker (``-n``: 20-69, 70-119,
    120-169, 170-219; two workers never share one), counted in turn from an offset of the
    process's (two test runs on one machine seldom meet)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw")
    slot = int(worker) % 4 if worker.isdigit() else 0
    return 20 + 50 * slot + next(_domains) % 50


@pytest.fixture
def ros2_env(monkeypatch) -> int:
    """DDS on the loopback interface only, multicast off (nothing leaves the machine), in a
    ROS domain of this test's own (processes it starts inherit both); the domain."""
    domain = next_domain()
    monkeypatch.setenv("CYCLONEDDS_URI", LOOPBACK_URI)
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    return domain


_STORE: Any = None


def store() -> Any:
    """rosbags' ROS 2 Humble types, with control_msgs' JointJog."""
    global _STORE
    if _STORE is None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        from qpik.ros2.msgs import JOINT_JOG_MSG

        _STORE = get_typestore(Stores.ROS2_HUMBLE)
        _STORE.register(get_types_from_msg(JOINT_JOG_MSG, "control_msgs/msg/JointJog"))
    return _STORE


def decode(data: bytes, msgtype: str) -> Any:
    """A ROS message's bytes (CDR, as on DDS) decoded by rosbags."""
    return store().deserialize_cdr(data, msgtype)


def encode(msg: Any, msgtype: str) -> bytes:
    """A rosbags message encoded by rosbags (CDR)."""
    return bytes(store().serialize_cdr(msg, msgtype))


class Tap:
    """Every sample of a topic, raw: ``(arrival [s, monotonic], bytes)``, read by a thread
    of its own until :meth:`close`.

    Args:
        node: A :class:`qpik.ros2.dds.Node`. topic: The ROS topic. cls: Its message class
            (for the DDS type name). sensor: Read with the sensor-data profile.
    """

    def __init__(self, node: Any, topic: str, cls: type, sensor: bool = True) -> None:
        from qpik.ros2.msgs import ros_type

        self.reader = node.reader(topic, cls, "test", sensor=sensor, depth=100_000)
        self.msgtype = ros_type(cls)
        self.samples: list[tuple[float, bytes]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from cyclonedds._clayer import ddspy_take
        from cyclonedds.core import InstanceState, SampleState, ViewState

        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        while not self._stop.is_set():
            got = ddspy_take(self.reader._ref, mask, 4096)
            now = time.monotonic()
            for data, info in got if not isinstance(got, int) else ():
                if info.valid_data:
                    self.samples.append((now, bytes(data)))
            time.sleep(0.002)

    def messages(self) -> list[Any]:
        """Every sample so far, decoded by rosbags."""
        return [decode(b, self.msgtype) for _, b in list(self.samples)]

    def count(self) -> int:
        return len(self.samples)

    def last(self) -> Any:
        """The newest sample, decoded (fails if none came)."""
        assert self.samples, f"nothing on {self.reader.topic.name}"
        return decode(self.samples[-1][1], self.msgtype)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def wait_matched(entity: Any, timeout: float = 10.0) -> None:
    """Until a writer has a matched reader, or a reader a matched writer (discovery)."""
    get = getattr(entity, "get_matched_subscriptions", None) or entity.get_matched_publications
    deadline = time.monotonic() + timeout
    while not get():
        assert time.monotonic() < deadline, f"nothing matched {entity.topic.name} in {timeout} s"
        time.sleep(0.02)
