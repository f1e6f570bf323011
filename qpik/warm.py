"""Every kernel compiled ahead of time, so that a first run is as fast as the second.

numba compiles a kernel the first time a process calls it and caches the machine code on
disk (:mod:`qpik._jit`). From an empty cache a run therefore waits for the compiler: 20
to 25 s of CPU for a stack's kernels (``stack_setup``, ``solve_levels``, the compiled
rows), against about 2 s for the whole run once they are cached. qpik pays that once, at
install time, instead of in a user's first run: the editable install's build hook
(``hatch_build.py``) calls :func:`compile_all`, and ``qpik compile`` does the same by hand
(after a wheel install, a numba upgrade, or with another ``NUMBA_CACHE_DIR``).

What is compiled is what the runs use, found by running them: every shipped task in full
(its controller, plant, safety filter, reference and summary), the service loop's driver
on every shipped service file, and a Franka plant's limit kernels (no robot needed).
Running them, rather than listing signatures, keeps the list from going stale: a kernel a
run calls is compiled because the run called it.

Why ahead of time, and not fewer or smaller kernels: a stack step's time is set by how many
Python-level calls it makes (:mod:`qpik._jit`), so its work is packed into a few large
kernels; numba's compile time grows with a kernel's size, and with ``NUMBA_OPT=1`` it
fell by only a tenth. Compiling at install keeps the step as fast as it is.
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context

__all__ = ["Compiled", "compile_all", "main", "warm_service", "warm_task"]


@dataclass(frozen=True)
class Compiled:
    """One piece compiled: its name, the CPU time it took [s] (loading what was cached
    already included), and why it failed (None: it did not; the other pieces go on, and
    what it would have compiled compiles on first use)."""

    name: str
    seconds: float  # [s] CPU time of its process
    failure: str | None = None


def warm_task(name: str) -> None:
    """Run shipped task ``name`` once in this process (nothing written), so that every
    kernel it calls is compiled into the cache."""
    import warnings

    from qpik.task import load_task

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        load_task(name).run()


def warm_service(name: str) -> None:
    """Build the service loop's controller and driver of shipped service file ``name``, as
    ``qpik serve`` does at start-up, so that their kernels are in the cache."""
    from qpik.build import build_controller
    from qpik.run.controller_like import warm_up_steps
    from qpik.service.loop.driver import ServiceDriver
    from qpik.service.spec import load_service

    spec = load_service(name)
    robot = spec.robot()
    controller = build_controller(spec.task, robot, spec.dt)
    for _ in warm_up_steps(controller, spec.start(robot)):
        pass
    ServiceDriver(robot, controller, spec.dt, spec.deceleration(robot))


def warm_franka() -> None:
    """Compile a Franka plant's kernels (its limits against what the robot received, the
    received log, the braking curves) on the shipped FR3 model, without a robot."""
    from qpik.build import build_robot
    from qpik.config import parse_task_config, read_task_dict
    from qpik.paths import resolve_task
    from qpik.run.franka import FRANKA_DT, warm_franka
    from qpik.run.franka_limits import FrankaLimits
    from qpik.run.franka_received import ReceivedLog

    robot = build_robot(parse_task_config(read_task_dict(resolve_task("fr3_square"))))
    limits = FrankaLimits(robot, FRANKA_DT)
    ReceivedLog(robot.v_max, robot.a_max, robot.j_max, FRANKA_DT)
    warm_franka(robot, limits, FRANKA_DT)


def _pieces() -> list[tuple[str, str]]:
    """``(kind, name)`` of every piece: the shipped tasks, services, and the Franka plant."""
    from qpik.paths import data_dir, shipped_tasks

    services = sorted(p.stem for p in data_dir("services").glob("*.yaml"))
    return (
        [("task", t) for t in shipped_tasks()]
        + [("service", s) for s in services]
        + [("franka", "plant")]
    )


def _warm(piece: tuple[str, str]) -> Compiled:
    """One piece warmed in this process, timed; its failure caught and said in one line."""
    kind, name = piece
    label = name if kind == "task" else f"{kind} {name}"
    t0 = time.process_time()
    try:
        if kind == "task":
            warm_task(name)
        elif kind == "service":
            warm_service(name)
        else:
            warm_franka()
    except Exception as exc:  # one piece's failure leaves the others to compile
        why = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return Compiled(label, time.process_time() - t0, why)
    return Compiled(label, time.process_time() - t0)


def compile_all(jobs: int | None = None, echo: bool = False) -> list[Compiled]:
    """Compile every kernel the shipped tasks, services and the Franka plant use, in
    ``jobs`` processes (default: one per core, at most 4), into this machine's cache.

    The pieces share most kernels, so one process first runs the largest (a two-arm
    stack, whose kernels every stack uses) and the others start once it has cached them:
    two processes compiling one kernel at once would each pay for it.
    """
    from qpik._jit import JIT_ENABLED

    if not JIT_ENABLED:
        return []
    pieces = _pieces()
    first = next(p for p in pieces if p[1].startswith("dual_ur10")) if pieces else None
    done = [_warm(first)] if first is not None else []
    if echo and done:
        _say(done[0])
    rest = [p for p in pieces if p != first]
    jobs = jobs or min(4, os.cpu_count() or 1)
    with ProcessPoolExecutor(jobs, mp_context=get_context("spawn")) as pool:
        for c in pool.map(_warm, rest):
            done.append(c)
            if echo:
                _say(c)
    return done


def _say(c: Compiled) -> None:
    line = f"  {c.name}: {c.seconds:.1f} s" if c.failure is None else f"  {c.name}: {c.failure}"
    print(line, file=sys.stderr, flush=True)


def main() -> None:
    """``python -m qpik.warm``: :func:`compile_all`, saying where the cache is."""
    import numba

    import qpik._jit  # noqa: F401  (points numba's cache at qpik's keyed folder)

    t0 = time.perf_counter()
    where = numba.config.CACHE_DIR or "numba's cache"  # type: ignore[attr-defined]
    print(f"qpik: compiling its kernels for this machine into {where}", file=sys.stderr)
    done = compile_all(echo=True)
    failed = [c.name for c in done if c.failure is not None]
    print(
        f"qpik: {len(done) - len(failed)} tasks and services compiled in "
        f"{time.perf_counter() - t0:.0f} s" + (f"; failed: {', '.join(failed)}" if failed else ""),
        file=sys.stderr,
    )
    if failed:
        sys.exit(1)


if __name__ == "__main__":
    main()
