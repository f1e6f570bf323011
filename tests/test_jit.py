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
