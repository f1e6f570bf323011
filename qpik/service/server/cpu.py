"""The service process's hold on the CPUs: the wake-up latency (``service.low_latency``)
and the CPU left to the loop process (``service.cpu``)."""

from __future__ import annotations

import contextlib
import os

from qpik.errors import ConfigError

__all__ = ["CPU_LATENCY_DEVICE", "hold_cpu_latency", "keep_off"]

#: The Linux PM QoS device: while a process holds it open with a value written, no CPU
#: enters an idle state whose exit takes longer than that many microseconds.
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"


def hold_cpu_latency(us: int = 0) -> int:
    """Ask Linux to keep every CPU's wake-up latency at most ``us`` microseconds (0: idle
    CPUs poll) for as long as the returned descriptor stays open (``service.low_latency``).

    Raises:
        ConfigError: The device is missing or not writable here (one line, naming the
            field and what to do).
    """
    import struct

    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    except OSError as exc:
        raise ConfigError(
            f"service.low_latency: cannot open {CPU_LATENCY_DEVICE} ({exc.strerror}): run as "
            "root or grant write access to it, or leave low_latency off"
        ) from None
    try:
        os.write(fd, struct.pack("i", int(us)))
    except OSError as exc:
        os.close(fd)
        raise ConfigError(
            f"service.low_latency: cannot write {CPU_LATENCY_DEVICE} ({exc.strerror})"
        ) from None
    return fd


def keep_off(cpu: int) -> None:
    """Keep every thread of this process (Zenoh's, the requests', the state stream's) and
    those it starts later, the loop process among them until it pins itself, off CPU
    ``cpu``, which the loop process takes (``service.cpu``).

    Raises:
        ConfigError: This machine has no CPU ``cpu``.
    """
    if not hasattr(os, "sched_setaffinity"):
        return
    count = os.cpu_count() or 1
    if not 0 <= cpu < count:
        raise ConfigError(f"service.cpu: this machine has CPUs 0 to {count - 1}")
    others = set(range(count)) - {cpu}
    if not others:
        return
    tids = os.listdir("/proc/self/task") if os.path.isdir("/proc/self/task") else ["0"]
    for tid in tids:
        with contextlib.suppress(OSError):  # a thread that ended meanwhile
            os.sched_setaffinity(int(tid), others)
