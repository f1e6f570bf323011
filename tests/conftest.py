"""Shared fixtures: the shipped robots and a seeded random generator."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import settings
from robotkit import make_robot

from qpik import Robot

# Property tests draw the same examples on every run (CI included): a failure reproduces.
settings.register_profile("qpik", derandomize=True, deadline=None)
settings.load_profile("qpik")


@pytest.fixture
def ur10() -> Robot:
    return make_robot("ur10")


@pytest.fixture
def sawyer() -> Robot:
    return make_robot("sawyer")


@pytest.fixture(params=["ur10", "sawyer"])
def robot(request) -> Robot:
    return make_robot(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


#: The test folders whose tests start processes (services, robots, the CLI's runs and
#: benchmarks): ``pytest -m "not slow"`` leaves them out for quick feedback.
SLOW = ("tests/service/", "tests/bench/", "tests/cli/", "tests/franka/")


def pytest_collection_modifyitems(config, items) -> None:
    """Mark the tests of the :data:`SLOW` folders ``slow``."""
    for item in items:
        if item.nodeid.startswith(SLOW):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def shipped_run(tmp_path_factory):
    """``shipped_run(name)``: the output folder of ``qpik run tasks/NAME.yaml`` and the
    command's output, run once per test session (the golden figures and the CLI's checks
    of the written files share it: each shipped task runs once)."""
    from pathlib import Path

    from typer.testing import CliRunner

    from qpik.cli import app

    tasks = Path(__file__).resolve().parent.parent / "tasks"
    done: dict[str, tuple[Path, object]] = {}

    def run(name: str):
        if name not in done:
            out = tmp_path_factory.mktemp("shipped") / name
            result = CliRunner().invoke(
                app, ["run", str(tasks / f"{name}.yaml"), "--out", str(out)]
            )
            import json

            verdict = json.loads((out / "summary.json").read_text())["verdict"]
            assert result.exit_code == (0 if verdict["done"] else 3), result.output
            done[name] = (out, result)
        return done[name]

    return run


@pytest.fixture(scope="module")
def franky():
    """A running franky-sim on 127.0.0.1 for one module of Franka tests (see frankakit.py;
    a test that kills it restarts it). Per module, not per session: it simulates at 1 kHz
    and takes most of a core while it runs, which the service tests after it need. Here,
    not in tests/franka/conftest.py: a second conftest module would shadow this one for
    the modules that import from it."""
    from frankakit import FrankySim, machine_lock

    with machine_lock("franky-sim"):  # (libfranka's ports: one simulator at a time)
        sim = FrankySim()
        sim.start()
        try:
            yield sim
        finally:
            sim.stop()
