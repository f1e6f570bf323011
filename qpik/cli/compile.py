"""``qpik compile``: every kernel compiled ahead of time (:mod:`qpik.warm`)."""

from __future__ import annotations

import time
from typing import Annotated

import typer

from qpik.cli.app import app, console, fail

__all__ = ["compile_kernels"]


@app.command("compile")
def compile_kernels(
    jobs: Annotated[
        int | None,
        typer.Option(
            "--jobs", min=1, help="Processes to compile in (default: one per core, at most 4)."
        ),
    ] = None,
) -> None:
    """Compile every kernel the shipped tasks, services and a Franka plant use into this
    machine's numba cache, so that no run waits for the compiler. `pip install -e .` does
    it already; run it after a wheel install, a numba upgrade, or with another
    NUMBA_CACHE_DIR."""
    import numba

    from qpik._jit import JIT_ENABLED
    from qpik.warm import compile_all

    if not JIT_ENABLED:
        fail("NUMBA_DISABLE_JIT is set: the kernels run as Python, there is nothing to compile")
    where = numba.config.CACHE_DIR or "numba's cache beside the sources"  # type: ignore[attr-defined]
    console.print(f"compiling into {where} ...", highlight=False)
    t0 = time.perf_counter()
    done = compile_all(jobs)
    failed = [c for c in done if c.failure is not None]
    console.print(
        f"compiled: {len(done) - len(failed)} tasks, services and plants in "
        f"{time.perf_counter() - t0:.0f} s",
        highlight=False,
    )
    if failed:  # the others are compiled; these compile on first use
        fail("; ".join(f"{c.name} did not run: {c.failure}" for c in failed))
