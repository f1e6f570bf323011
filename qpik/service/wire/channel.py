"""The pipes between the service process and its loop process: length-prefixed frames,
blocking on the service's side and non-blocking in the loop."""

from __future__ import annotations

import os
import select
import struct

__all__ = ["Channel"]


class Channel:
    """Length-prefixed frames on pipe descriptors (between the service process and the
    loop process, started as ``python -m qpik.service.loop`` so that it never re-imports a
    user's script).

    Blocking use (the service process): :meth:`send_bytes`, :meth:`recv_bytes`,
    :meth:`poll`. The loop process calls :meth:`nonblocking` once and then only
    :meth:`frames` and :meth:`send_nowait` / :meth:`flush` at its step boundaries: a
    syscall each, never a wait, and no thread of its own that would take the GIL from the
    loop when a frame arrives."""

    def __init__(self, read_fd: int | None, write_fd: int | None) -> None:
        self.r = None if read_fd is None else os.fdopen(read_fd, "rb", buffering=0)
        self.w = None if write_fd is None else os.fdopen(write_fd, "wb", buffering=0)
        self._in = bytearray()  # bytes read, not yet a whole frame
        self._out = bytearray()  # frames not yet written (the pipe was full)

    def send_bytes(self, data: bytes) -> None:
        self.w.write(struct.pack("<I", len(data)) + data)  # type: ignore[union-attr]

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

    def poll(self, timeout: float = 0.0) -> bool:
        assert self.r is not None, "a channel with a read end"
        return bool(select.select([self.r], [], [], timeout)[0])

    def nonblocking(self) -> None:
        """From now on reads and writes return at once (after a blocking start-up)."""
        for f in (self.r, self.w):
            if f is not None:
                os.set_blocking(f.fileno(), False)

    def frames(self) -> list[bytes]:
        """The whole frames that have arrived (none: an empty list, one read syscall).

        Raises:
            EOFError: The other end closed the pipe.
        """
        fd, buf = self.r.fileno(), self._in  # type: ignore[union-attr]
        while True:  # all that is there (a task's reference may be megabytes)
            try:
                chunk = os.read(fd, 1 << 16)
            except BlockingIOError:
                break
            if not chunk:
                raise EOFError
            buf += chunk
            if len(chunk) < 1 << 16:
                break
        out = []
        while len(buf) >= 4:
            (n,) = struct.unpack_from("<I", buf)
            if len(buf) < 4 + n:
                break
            out.append(bytes(buf[4 : 4 + n]))
            del buf[: 4 + n]
        return out

    def send_nowait(self, data: bytes) -> None:
        """Queue one frame and write what the pipe takes now (:meth:`flush`)."""
        self._out += struct.pack("<I", len(data)) + data
        self.flush()

    @property
    def pending(self) -> bool:
        """Whether frames wait to be written."""
        return bool(self._out)

    def flush(self, block: bool = False) -> None:
        """Write the queued frames: what the pipe takes now, or (``block``) all of them.

        Raises:
            OSError: The other end closed the pipe.
        """
        fd = self.w.fileno()  # type: ignore[union-attr]
        if block:
            os.set_blocking(fd, True)
        while self._out:
            try:
                written = os.write(fd, self._out)
            except BlockingIOError:
                return
            del self._out[:written]
