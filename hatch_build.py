"""The editable install's build hook: every kernel compiled ahead of time (:mod:`qpik.warm`).

``pip install -e .`` builds qpik's editable wheel in an environment holding qpik's runtime
dependencies (``require-runtime-dependencies`` in pyproject.toml). Before the wheel is
written, this hook runs ``python -m qpik.warm`` from the source tree there, which compiles
every kernel the shipped tasks, services and the Franka plant use into this machine's
numba cache (``~/.cache/qpik/numba/<hash of the kernel sources>``, or ``NUMBA_CACHE_DIR``),
so that the first ``qpik run`` is as fast as the second. The cache is keyed by the sources
and the files' paths, which an editable install shares with its build; a standard wheel
installs elsewhere, so its build skips the hook (``qpik compile`` does it after).

A compile that fails does not fail the install: qpik then compiles on first use, as it
would without the hook, and the hook says so.
"""

from __future__ import annotations

import os
import subprocess
import sys

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


class CompileKernels(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def initialize(self, version: str, build_data: dict) -> None:
        if version != "editable" or os.environ.get("QPIK_NO_COMPILE"):
            return
        # (pip's build environment reaches its packages through PYTHONPATH: keep it)
        paths = [self.root, *filter(None, [os.environ.get("PYTHONPATH")])]
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
        print("qpik: compiling its kernels for this machine (about a minute, once)", flush=True)
        done = subprocess.run([sys.executable, "-m", "qpik.warm"], cwd=self.root, env=env)
        if done.returncode != 0:
            print(
                f"qpik: compiling ahead of time failed (exit {done.returncode}); the kernels "
                "compile on first use instead (qpik compile does it by hand)",
                flush=True,
            )
