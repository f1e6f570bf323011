"""Arrays a kernel reads in place by address: one call instead of dozens of arguments.

A compiled call costs about 70 ns for each array it is given (numba unboxes every one:
its type, shape, strides and data pointer), so a kernel of 40 arrays spends 3 us before
its first instruction, more than the arithmetic of a control step's set-up. An
:class:`AddressTable` is made once, beside the buffers it names: one row per array, its
address and shape. A kernel then takes the one int64 table and makes its views with
:func:`f1` to :func:`f4` (float64 of 1 to 4 dimensions), :func:`i1`, :func:`i2` (int64)
and :func:`b1` (booleans), which cost nothing at run time. The owner keeps every array
alive and never replaces one (it writes into it).

:func:`mat` is the same for a kernel's scratch: a matrix view of part of a flat buffer.
numba's ``reshape`` checks the size in a C call of about 20 ns, and a step made about
forty of them (a microsecond); these views are built in place.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from qpik._jit import JIT_ENABLED, bools_at, floats_at, ints_at

__all__ = ["AddressTable", "b1", "f1", "f2", "f3", "f4", "i1", "i2", "mat"]

#: A table row: the address, then up to four dimensions (1 past the array's own).
ROW = 5


class AddressTable:
    """Rows ``(address, d0, d1, d2, d3)`` of C-contiguous float64, int64 or bool arrays,
    in the order added (the kernel's indices)."""

    def __init__(self) -> None:
        self._rows: list[list[int]] = []
        self._arrays: list[np.ndarray] = []  # (kept alive: the table points into them)

    def add(self, array: np.ndarray) -> int:
        """Add ``array``; its row's index.

        Raises:
            ValueError: Not C-contiguous, more than four dimensions, or another dtype.
        """
        if not array.flags.c_contiguous or array.ndim > ROW - 1:
            raise ValueError("an address table takes C-contiguous arrays of 1 to 4 dimensions")
        if array.dtype not in (np.float64, np.int64, np.bool_):
            raise ValueError(f"an address table takes float64, int64 or bool, not {array.dtype}")
        shape = list(array.shape) + [1] * (ROW - 1 - array.ndim)
        self._rows.append([int(array.__array_interface__["data"][0]), *shape])
        self._arrays.append(array)
        return len(self._rows) - 1

    def table(self) -> np.ndarray:
        """The rows as one (k, 5) int64 array."""
        return np.array(self._rows, dtype=np.int64).reshape(-1, ROW)


def _inline(fn: Any) -> Any:
    return numba.njit(cache=True, nogil=True, inline="always")(fn) if JIT_ENABLED else fn


@_inline
def f1(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 1-D float64 array."""
    return floats_at(t[i, 0], t[i, 1])


@_inline
def f2(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 2-D float64 array."""
    return floats_at(t[i, 0], (t[i, 1], t[i, 2]))


@_inline
def f3(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 3-D float64 array."""
    return floats_at(t[i, 0], (t[i, 1], t[i, 2], t[i, 3]))


@_inline
def f4(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 4-D float64 array."""
    return floats_at(t[i, 0], (t[i, 1], t[i, 2], t[i, 3], t[i, 4]))


@_inline
def i1(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 1-D int64 array."""
    return ints_at(t[i, 0], t[i, 1])


@_inline
def i2(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 2-D int64 array."""
    return ints_at(t[i, 0], (t[i, 1], t[i, 2]))


@_inline
def b1(t: np.ndarray, i: int) -> np.ndarray:
    """Row ``i`` of table ``t`` as a 1-D bool array."""
    return bools_at(t[i, 0], t[i, 1])


@_inline
def mat(buf: np.ndarray, start: int, rows: int, cols: int) -> np.ndarray:
    """``buf[start : start + rows * cols]`` as a C-ordered ``rows x cols`` view
    (``buf``: a contiguous 1-D float64 array, the view's owner)."""
    if start < 0 or start + rows * cols > len(buf) or buf.strides[0] != 8:
        raise IndexError("mat: the view does not lie in its contiguous buffer")
    return floats_at(buf[start:].ctypes.data, (rows, cols))
