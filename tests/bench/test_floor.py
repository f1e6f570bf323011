"""The floor case (:mod:`qpik.bench.floor`): three MuJoCo calls and one DAQP box QP a step,
on the benchmark's own stepper."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from qpik.bench import BenchConfig, Case, run_latency
from qpik.bench.cases import seed_task
from qpik.bench.floor import FloorDriver
from qpik.build import build_robot
from qpik.config import parse_task_config


def test_the_floor_solves_the_box_qp_on_this_steps_jacobian():
    """Each update leaves MuJoCo's Jacobian of the joints it was given (against a fresh
    mj_jacSite) and returns DAQP's optimum of its box QP: x = clip(-f, -v_max, v_max)
    with f from that Jacobian, inside the velocity box."""
    robot = build_robot(parse_task_config(seed_task("ur10", 50)))
    driver = FloorDriver(robot, robot.q_home())
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = robot.q_home() + rng.uniform(-0.5, 0.5, robot.n)
        x = driver.update(q, np.zeros(robot.n), 0, 0.0, 0.01).copy()
        d = mujoco.MjData(robot.model)
        d.qpos[robot.qpos_idx] = q
        mujoco.mj_forward(robot.model, d)
        jac = np.zeros((3, robot.model.nv))
        mujoco.mj_jacSite(robot.model, d, jac, None, robot.site_id)
        np.testing.assert_allclose(driver.jac, jac, atol=1e-12)
        f = np.zeros(robot.n)
        f[0] = -1e-3 * jac[2, robot.dof_idx[2]]
        np.testing.assert_allclose(x, np.clip(-f, -robot.v_max, robot.v_max), atol=1e-12)
        assert np.all(np.abs(x) <= robot.v_max)


def test_the_floor_is_a_latency_row_beside_the_qp_step():
    """The floor case runs as a latency row like any case (step and solve medians from the
    stepper's own record), so the targets can divide the QP step by it."""
    config = replace(BenchConfig.quick(), steps=60, warmup=10, jobs=1)
    rows = run_latency(
        [
            Case("ur10 floor", "ur10", floor=True),
            Case("ur10 qp daqp", "ur10", resolver={"name": "qp", "solver": "daqp"}),
        ],
        config,
    )
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(r["step_median_us"] > 0 and r["solve_median_us"] > 0 for r in rows)
