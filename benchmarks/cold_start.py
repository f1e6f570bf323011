"""A first run against the second: every shipped task after a fresh install, in a fresh
process each.

``python benchmarks/cold_start.py [TASK ...]`` measures, in fresh processes, with numba
caches of its own (``NUMBA_CACHE_DIR``):

- the install's compile: ``python -m qpik.warm`` (what ``pip install -e .`` runs, see
  ``hatch_build.py``) into an empty cache, timed once;
- for each task, ``qpik run TASK -q --no-plots --no-rerun`` on that cache twice: the
  first run after the install, and the second;
- for comparison, each task's run from an empty cache, as it was before qpik compiled at
  install time (and as it still is with ``QPIK_NO_COMPILE=1 pip install -e .``).

It prints the wall times and ratios, and writes ``benchmarks/latest/cold_start.json`` with
the machine and date, and its table into ``benchmarks/RESULTS.md`` (the section between
``<!-- cold_start:start -->`` and ``<!-- cold_start:end -->``, replaced). A run's exit
status 3 (the task not done) counts as a run.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timed(args: list[str], cache: Path) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, *args], env=env, capture_output=True, text=True, cwd=ROOT
    )
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 3):
        raise RuntimeError(f"{args}: exit {done.returncode}: {done.stderr.strip()}")
    return wall


def _run(task: str, cache: Path, out: Path) -> float:
    return _timed(
        ["-m", "qpik", "run", task, "-q", "--no-plots", "--no-rerun", "--out", str(out)], cache
    )


def main() -> None:
    tasks = sys.argv[1:] or sorted(p.stem for p in (ROOT / "tasks").glob("*.yaml"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        installed, out = Path(tmp) / "installed", Path(tmp) / "out"
        install = _timed(["-m", "qpik.warm"], installed)
        print(f"the install's compile (python -m qpik.warm): {install:.1f} s", flush=True)
        for task in tasks:
            first, second = _run(task, installed, out), _run(task, installed, out)
            with tempfile.TemporaryDirectory() as empty:
                uncompiled = _run(task, Path(empty), out)
            rows.append(
                {
                    "task": task,
                    "first_s": first,
                    "second_s": second,
                    "ratio": first / second,
                    "empty_cache_s": uncompiled,
                }
            )
            print(
                f"{task:28s} first {first:5.1f} s  second {second:5.1f} s  "
                f"{first / second:4.1f}x  (from an empty cache {uncompiled:5.1f} s)",
                flush=True,
            )
    result = {
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs, python {platform.python_version()}",
        "install_compile_s": install,
        "rows": rows,
    }
    path = ROOT / "benchmarks" / "latest" / "cold_start.json"
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {path.relative_to(ROOT)}")
    _report(result, ROOT / "benchmarks" / "RESULTS.md")


START, END = "<!-- cold_start:start -->", "<!-- cold_start:end -->"


def _report(result: dict, path: Path) -> None:
    """The table of ``result`` as RESULTS.md's cold-start section (replaced, or appended)."""
    rows = result["rows"]
    ratios = sorted(r["ratio"] for r in rows)
    lines = [
        START,
        "## A first run against the second (`python benchmarks/cold_start.py`)",
        "",
        f"Measured {result['date']} on {result['machine']}. `pip install -e .` compiles "
        "every kernel the shipped tasks, services and the Franka plant use "
        "(`hatch_build.py` runs `python -m qpik.warm`): into an empty numba cache that took "
        f"{result['install_compile_s']:.0f} s. Then each shipped task's `qpik run` twice, "
        "each in a fresh process (wall times; the runs write no figures and no recording). "
        "Target (issue 38): the first run at most 3x the second. The last column is the "
        "first run from an empty cache, as it was before the install compiled (and as it "
        "is with `QPIK_NO_COMPILE=1`).",
        "",
        "| task | first run [s] | second run [s] | ratio | from an empty cache [s] |",
        "|---|---|---|---|---|",
        *(
            f"| {r['task']} | {r['first_s']:.1f} | {r['second_s']:.1f} | {r['ratio']:.1f}x "
            f"| {r['empty_cache_s']:.1f} |"
            for r in rows
        ),
        "",
        f"Median ratio {ratios[len(ratios) // 2]:.2f}x, largest {ratios[-1]:.2f}x; "
        f"{sum(r['ratio'] <= 3 for r in rows)} of {len(rows)} tasks within 3x.",
        END,
    ]
    text = path.read_text()
    section = "\n".join(lines)
    if START in text:
        text = text[: text.index(START)] + section + text[text.index(END) + len(END) :]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    path.write_text(text)
    print(f"wrote its table into {path.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
