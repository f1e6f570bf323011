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


def test_the_cache_is_keyed_by_every_kernel_module():
    """KERNEL_MODULES lists every qpik module that defines a compiled function or an
    intrinsic (inlined into the kernels that call it), and numba's cache folder is the
    hash of their sources (under NUMBA_CACHE_DIR when set)."""
    from pathlib import Path

    import numba

    import qpik._jit as j

    root = Path(j.__file__).resolve().parent
    defining = {
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if any(mark in p.read_text() for mark in ("@kernel", "numba.njit", "@intrinsic"))
    }
    assert defining == set(j.KERNEL_MODULES)
    expected = j.cache_dir(
        (root / m for m in j.KERNEL_MODULES), Path(numba.config.CACHE_DIR).parent
    )
    assert Path(numba.config.CACHE_DIR) == expected


CALLER = """
import sys
from pathlib import Path
import numba
from qpik._jit import cache_dir
pkg = Path(sys.argv[1])
if sys.argv[2] == "keyed":
    numba.config.CACHE_DIR = str(cache_dir([pkg / "callee.py", pkg / "caller.py"], pkg / "cache"))
else:
    numba.config.CACHE_DIR = str(pkg / "cache" / "plain")
sys.path.insert(0, str(pkg))
import caller
print(caller.outer(1.0))
"""


def test_an_edited_callee_takes_effect_in_the_next_process(tmp_path):
    """A kernel calling another file's kernel, cached: after the callee is edited, the next
    process computes with the new callee (the cache keyed by both sources). numba's own
    key, the caller's file alone, would load the old machine code (numba issue 1833):
    shown by the same edit with a plain cache folder."""
    (tmp_path / "callee.py").write_text(
        "from qpik._jit import kernel\n\n@kernel\ndef inner(x):\n    return x + 1.0\n"
    )
    (tmp_path / "caller.py").write_text(
        "from qpik._jit import kernel\nfrom callee import inner\n\n"
        "@kernel\ndef outer(x):\n    return inner(x) * 10.0\n"
    )

    def run(mode: str) -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", CALLER, str(tmp_path), mode],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.split()

    assert run("keyed") == run("plain") == ["20.0"]  # compiled, and cached
    assert run("keyed") == run("plain") == ["20.0"]  # loaded from the caches
    (tmp_path / "callee.py").write_text(
        "from qpik._jit import kernel\n\n@kernel\ndef inner(x):\n    return x + 2.0\n"
    )
    assert run("keyed")[0] == "30.0"  # the edit took effect
    assert run("plain")[0] == "20.0"  # numba's own key: stale


def test_a_users_function_of_no_module_still_compiles_beside_qpik():
    """qpik listens to numba's compile events (to say once that its kernels compile). A
    user's function whose ``__module__`` is None (made by ``exec`` without ``__name__``)
    still compiles and runs once qpik is imported: the listener skips it, and stays ready
    to say its line for qpik's own first compile."""
    import numba
    import numpy as np

    import qpik._jit as j

    scope: dict = {}
    exec("def double(x):\n    return 2.0 * x\n", scope)
    assert scope["double"].__module__ is None
    said = j._FirstCompile.said
    assert numba.njit(scope["double"])(np.float64(1.5)) == 3.0
    assert j._FirstCompile.said == said
