"""The kernels' pure-Python mode (``NUMBA_DISABLE_JIT=1``): documented, and it gives the
compiled results."""

from __future__ import annotations

import json
import os
import subprocess
import sys

SCRIPT = """
import json, qpik, qpik._jit as j
s = qpik.run_task("ur10_seed").summary()
print(json.dumps({"jit": j.JIT_ENABLED, "e": s["max_e_pos"], "speed": s["max_joint_speed"]}))
"""


def _run(disable: bool) -> dict:
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1" if disable else "0"}
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_pure_python_mode_gives_the_compiled_results():
    """The default task with and without numba: the mode is what the flag says, and the
    figures agree to 1e-12 (the same arithmetic in the same order)."""
    compiled, python = _run(False), _run(True)
    assert compiled["jit"] is True and python["jit"] is False
    for key in ("e", "speed"):
        assert abs(compiled[key] - python[key]) <= 1e-12 * abs(compiled[key])


def test_a_kernel_reads_a_live_array_at_its_address():
    """floats_at: a kernel reads a float64 array through its address, in place (a value
    written after the address was taken is the one read); address_of refuses arrays that
    cannot be read so (-1: integers, a strided view, 2-D)."""
    import numpy as np

    from qpik._jit import address_of, floats_at, kernel

    @kernel
    def total(address: int, n: int) -> float:
        return floats_at(address, n).sum()

    a = np.zeros(4)
    address = address_of(a)
    a[:] = [1.0, 2.0, 3.5, -0.5]
    assert total(address, 4) == 6.0
    assert address_of(np.arange(3)) == -1
    assert address_of(np.zeros(6)[::2]) == -1
    assert address_of(np.zeros((2, 2))) == -1
