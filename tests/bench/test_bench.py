"""The benchmark harness on a tiny sweep: it runs, every row is filled, a broken case is a
failure row rather than a crash. (No test asserts a time.)"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from qpik import ConfigError
from qpik.bench import (
    BenchConfig,
    Case,
    check_joblib_backend,
    cluster,
    default_cases,
    load_baseline,
    run_bench,
    run_latency,
    run_sweep,
)
from qpik.bench.cases import seed_task
from qpik.bench.runner import CaseRunner
from qpik.bench.sweep import sweep_combos
from qpik.bench.targets import judge, load_targets

TINY = replace(BenchConfig.quick(), steps=60, warmup=10, jobs=1)


def test_latency_rows_are_filled_and_broken_cases_are_rows():
    """Closed form, QP, the mink baseline and a chain all give full rows; an unknown
    solver gives a failure row."""
    cases = [
        Case("ur10 dls", "ur10", resolver={"name": "dls", "damping": 0.05}),
        Case("ur10 qp daqp", "ur10", resolver={"name": "qp", "solver": "daqp"}),
        Case("ur10 mink.solve_ik baseline", "ur10", baseline=True),
        Case("chain12 qp daqp", "chain12", resolver={"name": "qp"}, group="scaling"),
        Case("ur10 broken", "ur10", resolver={"name": "qp", "solver": "no_such_solver"}),
    ]
    rows = {r["case"]: r for r in run_latency(cases, TINY)}
    assert set(rows) == {c.label for c in cases}
    for label in ("ur10 dls", "ur10 qp daqp", "ur10 mink.solve_ik baseline", "chain12 qp daqp"):
        row = rows[label]
        assert row["status"] == "ok"
        for key in (
            "step_median_us",
            "step_p99_us",
            "solve_median_us",
            "max_e_pos_mm",
            "max_joint_speed",
        ):
            assert np.isfinite(row[key]) and row[key] >= 0, (label, key)
    assert rows["ur10 qp daqp"]["qp_rel_diff_max"] < 1e-8
    assert rows["ur10 dls"]["ratio_to_dls"] == 1.0
    assert (
        rows["ur10 broken"]["status"].startswith("failed: ")
        and "no_such_solver" in rows["ur10 broken"]["status"]
    )


def test_a_case_failing_mid_run_is_a_failure_row(monkeypatch):
    """A resolver that raises during the run: the case ends as a failure row naming the step."""
    cases = [
        Case("ur10 dls", "ur10", resolver={"name": "dls"}),
        Case("ur10 bad", "ur10", resolver={"name": "pinv"}),
    ]
    original = CaseRunner.step

    def step(self, k):
        if self.case.label == "ur10 bad" and k == 5:
            raise RuntimeError("boom")
        original(self, k)

    monkeypatch.setattr(CaseRunner, "step", step)
    rows = {r["case"]: r for r in run_latency(cases, TINY)}
    assert rows["ur10 bad"]["status"] == "failed: step 5: boom"
    assert rows["ur10 dls"]["status"] == "ok"


def test_benchmark_step_is_the_controller_step():
    """A benchmark case steps the task's own controller on the shared stepper: the same
    commands as Controller.step integrated by hand."""
    from qpik.config import parse_task_config
    from qpik.task import build_task

    case = Case("ur10 qp daqp", "ur10", resolver={"name": "qp"})
    task = seed_task("ur10", 40)
    runner = CaseRunner(case, task, 40)
    for k in range(40):
        runner.step(k)
    t = build_task(parse_task_config({**task, "resolver": {"name": "qp"}}))
    q = t.q0.copy()
    for k in range(40):
        qd = t.controller.step(q, t.reference.sample(k))
        np.testing.assert_allclose(runner.log.qd[k], qd, atol=1e-12)
        q += qd * t.reference.dt


def test_sweep_runs_in_parallel_and_reports_failures():
    """A few sweep combinations through joblib (2 workers): rows filled, a bad one fails."""
    combos = [
        c for c in sweep_combos(1) if c["law"] == "quaternion" and c["task"] == "ur10_seed.yaml"
    ]
    bad = {**combos[0], "resolver": "broken", "resolver_cfg": {"name": "qp", "solver": "nope"}}
    rows = run_sweep(replace(TINY, jobs=2), combos + [bad])
    assert len(rows) == len(combos) + 1
    ok = [r for r in rows if r["resolver"] != "broken"]
    assert all(r["status"] == "ok" and np.isfinite(r["max_e_pos_mm"]) for r in ok)
    assert next(r for r in rows if r["resolver"] == "broken")["status"].startswith("failed")


def test_targets_are_judged_from_the_rows():
    """The targets table reads the goals off the latency rows: met, missed, or unknown
    (None) when the run lacks a case; the mink ratio is baseline over QP."""

    def row(case, **values):
        return {"case": case, "status": "ok", **values}

    rows = [
        row("ur10 qp daqp", step_median_us=10.0, qp_rel_diff_max=1e-14),
        row("ur10 mink.solve_ik baseline", step_median_us=55.0),
        row("ur10 inverse", step_median_us=9.0),
        row("ur10 qp osqp", qp_rel_diff_max=1e-9),
        row("sawyer qp osqp", qp_rel_diff_max=1e-5),
        row("ur10 qp daqp via qpsolvers", step_median_us=25.0),
    ]
    goals = {g["goal"].split(",")[0].split(" (")[0]: g for g in judge(rows)}
    assert goals["UR10 QP step"]["met"] is True
    assert goals["mink.solve_ik step / QP step"]["measured"] == 5.5
    assert goals["mink.solve_ik step / QP step"]["met"] is False
    assert goals["UR10 closed-form step"]["met"] is False
    assert goals["osqp vs closed form"]["measured"] == 1e-5  # the worse robot counts
    assert goals["osqp vs closed form"]["met"] is False
    assert goals["proxqp vs closed form"]["met"] is None  # not in this run
    assert goals["qpsolvers path over the direct DAQP call [us per step]"]["measured"] == 15.0


def test_sweep_runs_on_a_dask_cluster_given_by_its_address():
    """--joblib-backend dask --scheduler ADDRESS: the sweep's jobs run on that cluster's
    workers (its scheduler saw them) and give the same rows as the local run."""
    from distributed import LocalCluster

    combos = [
        c for c in sweep_combos(1) if c["law"] == "quaternion" and c["task"] == "ur10_seed.yaml"
    ][:2]
    local = run_sweep(replace(TINY, jobs=1, joblib_backend="sequential"), combos)
    with LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as lc:
        config = replace(TINY, jobs=2, joblib_backend="dask", scheduler=lc.scheduler_address)
        rows = run_sweep(config, combos)
        ran_there = [name for name in lc.scheduler.task_prefixes if "_sweep_job" in name]
    assert ran_there
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for a, b in zip(rows, local, strict=True):
        assert a["max_e_pos_mm"] == b["max_e_pos_mm"]


@pytest.mark.parametrize(
    ("backend", "scheduler", "message"),
    [
        ("nope", None, "is not one of"),
        ("loky", "tcp://10.0.0.5:8786", "only for the dask or ray backend"),
    ],
)
def test_bad_joblib_backends_are_one_line_errors(backend, scheduler, message):
    """An unknown backend, or a scheduler address for a local backend: ConfigError."""
    with pytest.raises(ConfigError, match=message):
        check_joblib_backend(backend, scheduler)


def test_errors_inside_a_callers_dask_client_pass_through():
    """With a dask client the caller made, cluster() uses it, and an error raised inside
    the sweep reaches the caller as itself."""
    from distributed import Client

    with (
        Client(processes=False, dashboard_address=None),
        pytest.raises(ValueError, match="x"),
        cluster("dask"),
    ):
        raise ValueError("x")


def test_targets_come_from_the_data_file_and_name_their_source():
    """The goals are read from qpik/bench/targets.json, which says where they come from;
    each goal's cases are cases the benchmark runs."""
    targets = load_targets()
    assert targets["source"]
    labels = {c.label for c in default_cases()}
    for goal in targets["goals"]:
        assert set(goal["cases"]) <= labels, goal["goal"]


def test_a_saved_run_is_put_beside_this_one(tmp_path):
    """With a saved results.json, each case's step median gets the saved one beside it and
    the ratio, in the rows, results.json and report.md."""
    saved = tmp_path / "saved.json"
    saved.write_text('{"latency": [{"case": "ur10 dls", "step_median_us": 4.0}]}')
    assert load_baseline(saved) == {"ur10 dls": 4.0}
    assert load_baseline(tmp_path / "missing.json") == {}
    config = replace(TINY, chains=())
    out = run_bench(tmp_path / "out", config, "test", sweep=False, baseline=saved)
    row = next(r for r in out["latency"] if r["case"] == "ur10 dls")
    assert row["baseline_step_median_us"] == 4.0
    assert row["vs_baseline"] == row["step_median_us"] / 4.0
    assert "saved.json" in out["report"].read_text()


def test_mink_baseline_stays_on_the_plants_joints():
    """The mink baseline integrates its own configuration as mink's examples do; it stays
    equal to the kinematic plant's joints (the same Euler step)."""
    from qpik.bench.runner import make_runner

    task = seed_task("ur10", 50)
    runner = make_runner(
        Case("ur10 mink.solve_ik baseline", "ur10", baseline=True), {"ur10": task}, 50
    )
    for k in range(50):
        runner.step(k)
    conf_q = runner.driver.configuration.q[runner.robot.qpos_idx]
    np.testing.assert_allclose(conf_q, runner.stepper.plant.q, atol=1e-12)


def test_mink_held_to_the_qps_joint_limits_keeps_the_joint_speeds():
    """The baseline with mink's VelocityLimit at the robot's v_max (the joint limits qpik's
    QP holds) commands no joint faster than its limit on the UR10's seed path, where
    plain mink, held only to the joint ranges, does (from about step 720, near the
    singular stretch)."""
    from qpik.bench.runner import make_runner

    steps = 1115
    task = seed_task("ur10", steps)
    worst = {}
    for velocity in (False, True):
        case = Case("ur10 mink", "ur10", baseline=True, baseline_velocity=velocity)
        runner = make_runner(case, {"ur10": task}, steps)
        for k in range(runner.N):
            runner.step(k)
        worst[velocity] = float(np.max(np.abs(runner.log.qd[: runner.N]) / runner.robot.v_max))
    assert worst[False] > 1.5  # [v_max]: plain mink breaks the speed limits here
    assert worst[True] <= 1.0 + 1e-6  # mink's own QP tolerance
