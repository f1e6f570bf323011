"""qpik._views: arrays a kernel reads and writes in place through an address table."""

from __future__ import annotations

import numpy as np
import pytest

from qpik._jit import kernel
from qpik._views import AddressTable, b1, f1, f2, f4, i1, i2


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
