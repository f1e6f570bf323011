"""qpik._views: arrays a kernel reads and writes in place through an address table."""

from __future__ import annotations

import numpy as np
import pytest

from qpik._jit import kernel
from qpik._views import AddressTable, b1, f1, f2, f4, i1, i2, mat


@kernel
def _touch(t: np.ndarray) -> float:
    """Read every view of the table :func:`test_a_kernel_reads_and_writes_each_view` makes,
    and write into each: 1-D, 2-D and 4-D floats, 1-D and 2-D ints, booleans."""
    a, m, big, k, kk, flags = f1(t, 0), f2(t, 1), f4(t, 2), i1(t, 3), i2(t, 4), b1(t, 5)
    total = a.sum() + m[1, 2] + big[1, 0, 2, 1] + k[2] + kk[1, 0] + flags[1]
    a[0], m[0, 1], big[0, 1, 0, 1], k[0], kk[0, 1], flags[0] = -1.0, -2.0, -3.0, -4, -5, True
    return total


def test_a_kernel_reads_and_writes_each_view():
    """Each kind of view reads the array's values at their shape, and a write lands in
    the caller's array (no copy either way)."""
    a, m = np.arange(3.0), np.arange(12.0).reshape(3, 4)
    big = np.arange(2 * 3 * 4 * 2, dtype=float).reshape(2, 3, 4, 2)
    k, kk = np.arange(4, dtype=np.int64), np.arange(6, dtype=np.int64).reshape(2, 3)
    flags = np.array([False, True])
    table = AddressTable()
    for x in (a, m, big, k, kk, flags):
        table.add(x)
    want = a.sum() + m[1, 2] + big[1, 0, 2, 1] + k[2] + kk[1, 0] + 1.0
    assert _touch(table.table()) == want
    assert (a[0], m[0, 1], big[0, 1, 0, 1], k[0], kk[0, 1]) == (-1.0, -2.0, -3.0, -4, -5)
    assert flags[0]


@pytest.mark.parametrize(
    "array",
    [np.zeros((3, 4))[:, :2], np.zeros(3, dtype=np.float32), np.zeros((1, 1, 1, 1, 1))],
)
def test_an_array_a_view_cannot_read_is_refused(array):
    """A strided view, another dtype or five dimensions: refused at the table, not read
    wrong in the kernel."""
    with pytest.raises(ValueError, match="address table takes"):
        AddressTable().add(array)


@kernel
def _scratch(buf: np.ndarray, start: int, rows: int, cols: int) -> np.ndarray:
    """Write ``10 i + j`` into a ``rows x cols`` :func:`mat` view of ``buf`` at ``start``,
    and return a copy of what the view reads back."""
    v = mat(buf, start, rows, cols)
    for i in range(rows):
        for j in range(cols):
            v[i, j] = 10.0 * i + j
    return v.copy()


@pytest.mark.parametrize(("start", "rows", "cols"), [(0, 3, 4), (5, 2, 6), (13, 1, 1), (20, 0, 3)])
def test_a_scratch_matrix_is_its_slice_of_the_buffer(start, rows, cols):
    """A kernel's scratch matrix (``mat``) is numpy's ``buf[start:start + r c].reshape(r, c)``
    of the buffer: what the kernel writes lands there, in C order, and nothing around it."""
    buf = np.full(20, -1.0)
    got = _scratch(buf, start, rows, cols)
    want = np.full(20, -1.0)
    want[start : start + rows * cols] = (10.0 * np.arange(rows)[:, None] + np.arange(cols)).ravel()
    np.testing.assert_array_equal(buf, want)
    np.testing.assert_array_equal(got, want[start : start + rows * cols].reshape(rows, cols))


@pytest.mark.parametrize(
    ("buf", "start", "rows", "cols"),
    [(np.zeros(20), 15, 2, 3), (np.zeros(20), -1, 1, 1), (np.zeros(40)[::2], 0, 2, 2)],
)
def test_a_scratch_matrix_outside_its_buffer_is_refused(buf, start, rows, cols):
    """A view past the buffer's end, before its start, or on a strided buffer raises,
    where an unchecked view would read and write memory that is not the buffer's."""
    with pytest.raises(IndexError, match="does not lie in its contiguous buffer"):
        _scratch(buf, start, rows, cols)
