"""What an import costs, in fresh interpreters, several times each (median and max).

``python benchmarks/imports.py [RUNS]`` times, each in its own ``python -c``:

* ``client``: ``from qpik.client import Client`` (a dashboard or a script that only talks
  to a service);
* ``package``: ``import qpik`` (its names load on first use);
* ``cli``: ``import qpik.cli`` (what every ``qpik`` command loads before it runs: ``qpik
  client``, ``--help``, a bad flag need nothing more);
* ``controller``: ``import qpik; qpik.Controller; qpik.run_task`` (the whole controller:
  numba, MuJoCo, the solvers).

The times are the interpreter's own wall clock from start to the import's end, so the
rows compare with each other in one run; on a loaded machine all of them grow.
"""

from __future__ import annotations

import statistics
import subprocess
import sys

CASES = {
    "client": "from qpik.client import Client",
    "package": "import qpik",
    "cli": "import qpik.cli",
    "controller": "import qpik; qpik.Controller; qpik.run_task",
}


def seconds(code: str) -> float:
    """[s] one fresh interpreter's start plus ``code``."""
    probe = f"import time; t0 = time.perf_counter(); {code}; print(time.perf_counter() - t0)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 7
    print(f"| import ({runs} fresh interpreters) | median [s] | max [s] |")
    print("|---|---|---|")
    for name, code in CASES.items():
        times = [seconds(code) for _ in range(runs)]
        print(f"| {name}: `{code}` | {statistics.median(times):.3f} | {max(times):.3f} |")


if __name__ == "__main__":
    main()
