"""The benchmark harness behind ``qpik bench``: latency, accuracy, safety, agreement, scaling.

Latency is measured in one process, all cases interleaved round robin in blocks of steps
(a block of case 1, then of case 2, ..., then the next block of case 1), so that machine
drift hits every case alike while each case runs warm within its block, as a servo loop
running one controller does (step-by-step interleaving of 60 cases measured every case
2 to 4 times slower, from caches alone); medians and tails
over the steps after a warm-up; ratios to the closed-form DLS step of the same robot
measured in the same loop. A case's step replicates :meth:`qpik.Controller.step`
(kinematics, law, resolver, finiteness check) plus the Euler integration; the "solve"
time is the resolver alone. The outside baseline is plain ``mink.solve_ik`` with a
FrameTask, a PostureTask and a ConfigurationLimit on the same model and targets.

The accuracy sweep (robots x laws x resolvers x tasks x random starts) runs whole tasks in
parallel processes through joblib; a joblib backend (``loky`` by default, ``dask`` or
``ray`` where installed) runs the same sweep on a cluster unchanged.
"""

from __future__ import annotations

import contextlib
import json
import math
import platform
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from qpik.config import parse_task_config, read_task_dict
from qpik.errors import ConfigError
from qpik.laws._kernels import quaternion_task
from qpik.paths import data_dir
from qpik.record import Results, StepLog
from qpik.reference import Reference
from qpik.resolvers.qp._kernels import clip_finite
from qpik.run.kinematic import KinematicPlant
from qpik.run.stepper import Stepper, Tracking
from qpik.task import build_task

__all__ = [
    "JOBLIB_BACKENDS",
    "BenchConfig",
    "Case",
    "check_joblib_backend",
    "cluster",
    "default_cases",
    "run_bench",
    "run_latency",
    "run_sweep",
    "targets",
]


@dataclass(frozen=True)
class Case:
    """One thing to time: a robot, a law, a resolver config (or the mink baseline)."""

    label: str
    robot: str  # ur10 | sawyer | chainN
    law: str = "quaternion"
    resolver: dict = field(default_factory=dict)
    baseline: bool = False  # plain mink.solve_ik (FrameTask + PostureTask + limit)
    group: str = "main"  # main | scaling | constraints


@dataclass(frozen=True)
class BenchConfig:
    """How much to measure."""

    steps: int = 8000  # control steps per case (the seed path at about 1 kHz)
    warmup: int = 500  # steps left out of the latency statistics
    chains: tuple[int, ...] = (12, 24, 48)
    sweep_starts: int = 3  # random starts per sweep combination
    jobs: int = -1  # joblib workers for the sweep
    joblib_backend: str = "loky"  # one of JOBLIB_BACKENDS
    scheduler: str | None = None  # dask scheduler / ray cluster address (None: local)
    block: int = 100  # steps of one case before the next case's (round robin)

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(steps=2200, warmup=200, chains=(12,), sweep_starts=1)


def _qp(solver: str = "daqp", **extra: Any) -> dict:
    return {"name": "qp", "solver": solver, **extra}


def default_cases(quick: bool = False, solvers: Sequence[str] | None = None) -> list[Case]:
    """The cases of a run: closed forms, each installed QP solver, mink, the baseline,
    then scaling (joints, constraints)."""
    from qpik.resolvers import available_solvers

    installed = [s for s in (solvers or available_solvers()) if s != "highs" or not quick]
    cases: list[Case] = []
    for robot in ("ur10", "sawyer"):
        square = robot == "ur10"
        cases += [
            Case(f"{robot} dls", robot, resolver={"name": "dls", "damping": 0.05}),
            Case(
                f"{robot} {'inverse' if square else 'pinv'}",
                robot,
                resolver={"name": "inverse" if square else "pinv"},
            ),
        ]
        if not square:
            ns = {"objective": "manipulability", "gain": 50.0}
            cases.append(
                Case(f"{robot} pinv+nullspace", robot, resolver={"name": "pinv", "nullspace": ns})
            )
            cases.append(
                Case(f"{robot} qp daqp strict+nullspace", robot, resolver=_qp(nullspace=ns))
            )
            cases.append(
                Case(
                    f"{robot} qp daqp weighted+nullspace",
                    robot,
                    resolver=_qp(nullspace=ns, priority="weighted"),
                )
            )
        for solver in installed:
            if quick and solver not in ("daqp", "osqp", "proxqp"):
                continue
            cases.append(Case(f"{robot} qp {solver}", robot, resolver=_qp(solver)))
        cases.append(Case(f"{robot} qp daqp dls-twin", robot, resolver=_qp(damping=0.05)))
        cases.append(
            Case(f"{robot} qp daqp via qpsolvers", robot, resolver=_qp(backend="qpsolvers"))
        )
        cases.append(Case(f"{robot} qp daqp via mink", robot, resolver=_qp(backend="mink")))
        cases.append(Case(f"{robot} mink.solve_ik baseline", robot, baseline=True))
        if not quick:
            for law in ("euler", "angle_axis", "open_loop"):
                cases.append(
                    Case(
                        f"{robot} {law} dls",
                        robot,
                        law=law,
                        resolver={"name": "dls", "damping": 0.05},
                    )
                )
    # Scaling with the number of constraints (UR10, DAQP).
    limit_sets = {
        "no limits": {"position": False, "velocity": False},
        "position": {"position": True, "velocity": False},
        "position+velocity": {"position": True, "velocity": True},
        "position+velocity+acceleration": {
            "position": True,
            "velocity": True,
            "acceleration": 50.0,
        },
    }
    for name, limits in limit_sets.items():
        cases.append(
            Case(f"ur10 qp daqp [{name}]", "ur10", resolver=_qp(limits=limits), group="constraints")
        )
    return cases


def scaling_cases(chains: Sequence[int]) -> list[Case]:
    """Per-step cost against the number of joints: synthetic chains."""
    out = []
    for n in chains:
        robot = f"chain{n}"
        out += [
            Case(f"{robot} dls", robot, resolver={"name": "dls", "damping": 0.05}, group="scaling"),
            Case(f"{robot} pinv", robot, resolver={"name": "pinv"}, group="scaling"),
            Case(f"{robot} qp daqp", robot, resolver=_qp(), group="scaling"),
            Case(f"{robot} qp proxqp", robot, resolver=_qp("proxqp"), group="scaling"),
        ]
    return out


# --------------------------------------------------------------------------- tasks
def _seed_task(robot: str, steps: int) -> dict:
    data = read_task_dict(data_dir("tasks") / f"{robot}_seed.yaml")
    data["reference"]["substeps"] = 49  # the seed path at about 1 kHz (dt = 0.996 ms)
    data["resolver"] = {}
    data["name"] = f"bench_{robot}"
    return data


def _chain_task(n: int, folder: Path) -> dict:
    from qpik.model.robot import Robot

    path = folder / f"chain{n}.xml"
    if not path.exists():
        from qpik.model.synthetic import write_serial_chain

        write_serial_chain(n, folder)
    q0 = [0.25 * (-1) ** i for i in range(n)]
    robot = Robot(path, "tip")
    p, quat = robot.fk(np.array(q0))
    offsets = [[0, 0, 0], [0.05, 0, 0], [0.05, 0.05, 0], [0, 0.05, 0]]
    waypoints = [{"position": list(p + o), "quat": list(quat)} for o in offsets]
    return {
        "name": f"bench_chain{n}",
        "robot": {"model": str(path), "site": "tip"},
        "reference": {
            "type": "waypoints",
            "waypoints": waypoints,
            "closed": True,
            "duration": 8.0,
            "dt": 0.001,
        },
        "start": {"q": q0},
    }


# ------------------------------------------------------------------------- runners
class _Runner:
    """One case: the task's controller on the kinematic plant, stepped by the shared
    :class:`~qpik.run.stepper.Stepper` one step at a time (so cases can interleave),
    recording into its :class:`~qpik.record.StepLog` (``cycle_ns``: the whole step with
    the integration; the controller's ``solve_ns``: the resolver alone)."""

    def __init__(self, case: Case, task: dict, steps: int) -> None:
        self.case = case
        self.failed: str | None = None
        data = {**task, "law": {**task.get("law", {}), "name": case.law}, "resolver": case.resolver}
        t = build_task(parse_task_config(data, source=case.label))
        self.robot, reference = t.robot, t.reference
        self.N = min(steps, len(reference))
        if len(reference) > self.N:  # the recorded stretch, so Results line up with it
            reference = Reference(
                reference.dt, reference.position[: self.N], reference.quat[: self.N],
                reference.linear_velocity[: self.N], reference.angular_velocity[: self.N],
            )  # fmt: skip
        self.reference = reference
        self.controller = t.controller
        self.solve = np.zeros(self.N, dtype=np.int64)
        self.stepper = self._stepper(t)
        self.log = self.stepper.log
        self.stepper.reset()

    def _stepper(self, t) -> Stepper:
        plant = KinematicPlant(t.q0, self.reference.dt)
        driver = Tracking(self.controller, self.reference)
        return Stepper(self.robot, driver, plant, StepLog(self.N, self.robot.n))

    def step(self, k: int) -> None:
        self.stepper.step(k)
        self.solve[k] = self.stepper.driver.controller.solve_ns

    def results(self) -> Results:
        """What was recorded, as a run's Results (accuracy and safety come from there)."""
        log = self.log
        return log.results(self.robot, self.reference, self.stepper.plant.final_q(), {})


class MinkBaselineDriver:
    """Plain mink as the driver: FrameTask (dead-beat, no feedforward) + PostureTask +
    ConfigurationLimit, set up as mink's arm examples do, solved by ``mink.solve_ik``
    from the measured joints."""

    controller = None

    def __init__(self, robot, reference: Reference, q0: np.ndarray) -> None:
        import mink

        self._mink = mink
        self.robot, self.reference = robot, reference
        model = robot.model
        self._full = model.qpos0.copy()
        self.configuration = mink.Configuration(model, q=self._full_q(q0))
        self.frame = mink.FrameTask(
            robot.site_name, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1.0
        )
        self.posture = mink.PostureTask(model, cost=1e-2)
        self.posture.set_target(self.configuration.q.copy())
        self.limits = [mink.ConfigurationLimit(model)]
        self.solve_ns = 0

    def _full_q(self, q: np.ndarray) -> np.ndarray:
        self._full[self.robot.qpos_idx] = q
        return self._full

    def reset(self) -> None:
        return None

    def command(self, q: np.ndarray, qvel: np.ndarray, k: int, t: float) -> np.ndarray:
        mink, conf = self._mink, self.configuration
        sample = self.reference.sample(k)
        conf.update(self._full_q(q))
        target = mink.SE3.from_rotation_and_translation(mink.SO3(sample.quat), sample.position)
        self.frame.set_target(target)
        t0 = time.perf_counter_ns()
        v = mink.solve_ik(
            conf, [self.frame, self.posture], self.reference.dt, "daqp", damping=1e-3,
            limits=self.limits,
        )  # fmt: skip
        self.solve_ns = time.perf_counter_ns() - t0
        return v[self.robot.dof_idx]

    def problem(self):
        return None


class _MinkBaseline(_Runner):
    """The plain ``mink.solve_ik`` baseline on the same stepper and plant."""

    def _stepper(self, t) -> Stepper:
        plant = KinematicPlant(t.q0, self.reference.dt)
        self.driver = MinkBaselineDriver(self.robot, self.reference, t.q0)
        return Stepper(self.robot, self.driver, plant, StepLog(self.N, self.robot.n))

    def step(self, k: int) -> None:
        self.stepper.step(k)
        self.solve[k] = self.driver.solve_ns


def _make_runner(case: Case, tasks: dict[str, dict], steps: int) -> _Runner:
    cls = _MinkBaseline if case.baseline else _Runner
    return cls(case, tasks[case.robot], steps)


# ------------------------------------------------------------------------- latency
def _stats(ns: np.ndarray) -> dict[str, float]:
    us = ns / 1e3
    return {
        "median": float(np.median(us)),
        "p95": float(np.percentile(us, 95)),
        "p99": float(np.percentile(us, 99)),
    }


def _row(r: _Runner, warmup: int) -> dict[str, Any]:
    row: dict[str, Any] = {"case": r.case.label, "robot": r.case.robot, "group": r.case.group}
    if r.failed is not None:
        row["status"] = f"failed: {r.failed}"
        return row
    sl = slice(warmup, r.N)
    whole, solve = _stats(r.log.cycle_ns[sl]), _stats(r.solve[sl])
    row.update(
        status="ok",
        step_median_us=whole["median"],
        step_p95_us=whole["p95"],
        step_p99_us=whole["p99"],
    )
    row.update(
        solve_median_us=solve["median"], solve_p95_us=solve["p95"], solve_p99_us=solve["p99"]
    )
    res = r.results()
    s = res.summary()
    cond = res.cond
    high = cond >= np.percentile(cond, 95)
    lv = s["limit_violations"]
    row.update(
        max_e_pos_mm=1e3 * s["max_e_pos"],
        rms_e_pos_mm=1e3 * s["rms_e_pos"],
        max_e_ori_deg=math.degrees(s["max_e_ori"]),
        rms_e_ori_deg=math.degrees(s["rms_e_ori"]),
        max_cond=float(np.nanmax(np.where(np.isfinite(cond), cond, np.nan))),
        e_pos_near_singularity_mm=1e3 * float(res.e_pos[high].max()),
        max_joint_speed=s["max_joint_speed"],
        position_violation_steps=lv["position_steps"],
        position_violation_worst=lv["position_worst"],
        velocity_violation_steps=lv["velocity_steps"],
        velocity_violation_worst=lv["velocity_worst"],
    )
    if "qp" in s:
        qp = s["qp"]
        row.update(
            qp_rel_diff_median=qp["median_qd_diff_rel_inactive"],
            qp_rel_diff_max=qp["max_qd_diff_rel_inactive"],
            qp_fallback_steps=qp["status_counts"]["fallback"],
            qp_failed_steps=qp["status_counts"]["failed"],
            qp_limited_steps=qp["status_counts"]["limited"],
        )
    return row


def run_latency(
    cases: Sequence[Case],
    config: BenchConfig,
    tasks: dict[str, dict] | None = None,
    progress: Callable[[int, int], None] | None = None,
    raw: dict[str, np.ndarray] | None = None,
) -> list[dict[str, Any]]:
    """Time all cases interleaved; one row per case (failures as rows, not crashes).

    ``raw``, if given, receives each case's step times [ns] after the warm-up."""
    workdir = Path(tempfile.mkdtemp(prefix="qpik-bench-"))
    tasks = dict(tasks or {})
    for case in cases:
        if case.robot not in tasks:
            if case.robot.startswith("chain"):
                tasks[case.robot] = _chain_task(int(case.robot[5:]), workdir)
            else:
                tasks[case.robot] = _seed_task(case.robot, config.steps)
    runners: list[_Runner] = []
    broken: list[dict] = []
    for case in cases:
        try:
            runners.append(_make_runner(case, tasks, config.steps))
        except Exception as exc:  # a broken case is a failure row, not a crash
            broken.append(
                {
                    "case": case.label,
                    "robot": case.robot,
                    "group": case.group,
                    "status": f"failed: {exc}",
                }
            )
    steps = max((r.N for r in runners), default=0)
    block = max(1, config.block)
    for start in range(0, steps, block):
        for r in runners:
            for k in range(start, min(start + block, r.N)):
                if r.failed is not None:
                    break
                try:
                    r.step(k)
                except Exception as exc:
                    r.failed = f"step {k}: {exc}"
        if progress is not None:
            progress(min(start + block, steps), steps)
    rows = []
    for r in runners:
        warmup = min(config.warmup, max(0, r.N - 1))
        rows.append(_row(r, warmup))
        if raw is not None and r.failed is None:
            raw[r.case.label] = r.log.cycle_ns[warmup : r.N].astype(float)
    rows += broken
    # Ratios to the closed-form DLS step of the same robot, from the same loop.
    dls = {
        row["robot"]: row["step_median_us"]
        for row in rows
        if row["case"].endswith(" dls") and row["status"] == "ok"
    }
    for row in rows:
        if row.get("status") == "ok" and row["robot"] in dls:
            row["ratio_to_dls"] = row["step_median_us"] / dls[row["robot"]]
    return rows


# ----------------------------------------------------------------------- breakdown
def breakdown(calls: int = 5000) -> list[dict[str, Any]]:
    """Where one UR10 step's time goes (median of ``calls`` calls each) [us]."""
    data = _seed_task("ur10", 100)
    out: list[dict[str, Any]] = []
    for label, resolver in (("dls", {"name": "dls", "damping": 0.05}), ("qp daqp", {"name": "qp"})):
        out += _breakdown_for(label, resolver, data, calls)
    return out


def _breakdown_for(label: str, resolver: dict, data: dict, calls: int) -> list[dict[str, Any]]:
    import ctypes

    import daqp
    import mujoco

    t = build_task(parse_task_config({**data, "resolver": resolver}))
    robot, law, res = t.robot, t.controller.law, t.controller.resolver
    q, s = t.q0, t.reference.sample(100)
    robot.update(q)
    pb = law.problem(s)
    m, d = robot.model, robot.data
    err, v, quat, k = np.empty(7), np.empty(6), robot.quat().copy(), np.ones(6)
    parts: dict[str, Callable[[], Any]] = {
        "whole controller step": lambda: t.controller.step(q, s),
        "robot.update (qpos, mj_kinematics, mj_comPos)": lambda: robot.update(q),
        "  mj_kinematics": lambda: mujoco.mj_kinematics(m, d),
        "  mj_comPos": lambda: mujoco.mj_comPos(m, d),
        "law.problem (quaternion error, v)": lambda: law.problem(s),
        "  mj_jacSite (robot.jacobian)": lambda: robot.jacobian(),
        "  mju_mat2Quat (robot.quat)": lambda: robot.quat(),
        "  errors and v (quaternion_task kernel)": lambda: quaternion_task(
            s.position, robot.position, s.quat_error_matrix, quat, k, s.twist, err, v
        ),
        f"resolver.solve ({label})": lambda: res.solve(pb, q),
    }
    if res.name == "qp":
        lb, ub = res.bounds(q)
        up, lo = np.concatenate([ub, pb.v]), np.concatenate([lb, pb.v])
        sense = np.zeros(12, dtype=ctypes.c_int)
        sense[6:] = 5
        eye, zero = np.eye(6), np.zeros(6)
        model = daqp.Model()
        model.setup(eye, zero, pb.J.copy(), up.copy(), lo.copy(), sense)
        backend, qd = res.backend, np.empty(6)
        path = backend.name
        parts["  bounds (position, velocity: velocity_box kernel)"] = lambda: res.bounds(q)
        eye6, c0, b = np.eye(6), np.zeros(6), res.box.rhs[0]
        parts[f"  backend.solve ({path}: update + solve)"] = lambda: backend.solve(
            eye6, c0, pb.J, b, lb, ub, False
        )
        parts["  clip into the box + finiteness check (kernel)"] = lambda: clip_finite(
            pb.v, lb, ub, qd
        )
        parts["  for comparison: daqp.Model update + solve (same QP)"] = lambda: (
            model.update(A=pb.J, bupper=up, blower=lo),
            model.solve(),
        )
        parts["  for comparison: daqp.solve (one call, same QP)"] = lambda: daqp.solve(
            eye, zero, pb.J, up, lo, sense
        )
    out = []
    clock = time.perf_counter_ns
    for name, fn in parts.items():
        for _ in range(200):
            fn()
        samples = np.empty(calls)
        for i in range(calls):
            t0 = clock()
            fn()
            samples[i] = clock() - t0
        out.append({"resolver": label, "part": name, "median_us": float(np.median(samples)) / 1e3})
    return out


# --------------------------------------------------------------------------- sweep
def _sweep_job(combo: dict) -> dict:
    from qpik.task import load_task

    row = dict(combo)
    try:
        overrides = {
            "law.name": combo["law"],
            "resolver": combo["resolver_cfg"],
            "start.ik_guess": combo["guess"],
        }
        s = load_task(data_dir("tasks") / combo["task"], overrides).run().summary()
        qp = s.get("qp", {})
        row.update(
            status="ok",
            max_e_pos_mm=1e3 * s["max_e_pos"],
            rms_e_pos_mm=1e3 * s["rms_e_pos"],
            max_e_ori_deg=math.degrees(s["max_e_ori"]),
            max_joint_speed=s["max_joint_speed"],
            position_violation_steps=s["limit_violations"]["position_steps"],
            velocity_violation_steps=s["limit_violations"]["velocity_steps"],
            qp_fallback_steps=qp.get("status_counts", {}).get("fallback"),
        )
    except Exception as exc:
        row["status"] = f"failed: {str(exc)[:120]}"
    row.pop("resolver_cfg")
    row["guess"] = " ".join(f"{g:.2f}" for g in row["guess"])
    return row


def sweep_combos(starts: int, seed: int = 0) -> list[dict]:
    """Robots x laws x resolvers x tasks x random starts (perturbed shipped guesses)."""
    rng = np.random.default_rng(seed)
    tasks = {
        "ur10": ["ur10_seed.yaml", "ur10_elbow_limit_qp.yaml", "ur10_physics_qp.yaml"],
        "sawyer": ["sawyer_seed.yaml"],
    }
    resolvers = {
        "closed form": {"name": "pinv"},
        "dls": {"name": "dls", "damping": 0.05},
        "qp daqp": {"name": "qp", "solver": "daqp"},
    }
    combos = []
    for robot, files in tasks.items():
        for task in files:
            base = read_task_dict(data_dir("tasks") / task)
            guess0 = np.array(base["start"]["ik_guess"])
            for i in range(starts):
                guess = (guess0 + (rng.normal(scale=0.1, size=len(guess0)) if i else 0.0)).tolist()
                for law in ("quaternion", "angle_axis", "euler", "open_loop"):
                    for rname, rcfg in resolvers.items():
                        combos.append(
                            {
                                "robot": robot,
                                "task": task,
                                "start": i,
                                "law": law,
                                "resolver": rname,
                                "resolver_cfg": rcfg,
                                "guess": guess,
                            }
                        )
    return combos


#: joblib backends the sweep runs on: joblib's own, and the cluster ones.
JOBLIB_BACKENDS = ("loky", "multiprocessing", "threading", "sequential", "dask", "ray")
_CLUSTER_PACKAGES = {"dask": ("distributed", "dask[distributed]"), "ray": ("ray", "ray")}


def check_joblib_backend(backend: str, scheduler: str | None = None) -> None:
    """Raise a one-line ConfigError for an unknown backend, a cluster backend whose
    package is missing, or a scheduler address given to a local backend."""
    import importlib.util

    if backend not in JOBLIB_BACKENDS:
        raise ConfigError(
            f"--joblib-backend: {backend!r} is not one of {', '.join(JOBLIB_BACKENDS)}"
        )
    if backend in _CLUSTER_PACKAGES:
        module, pip_name = _CLUSTER_PACKAGES[backend]
        if importlib.util.find_spec(module) is None:
            raise ConfigError(
                f"--joblib-backend: {backend!r} needs {module}, which is not installed here; "
                f"install it with: pip install '{pip_name}'"
            )
    elif scheduler is not None:
        raise ConfigError(f"--scheduler: only for the dask or ray backend, not {backend!r}")


@contextlib.contextmanager
def cluster(backend: str, scheduler: str | None = None):
    """Connect the sweep to a cluster for the ``dask`` and ``ray`` joblib backends.

    dask: the default ``distributed.Client`` if the caller made one, else a client of the
    scheduler at ``scheduler`` (e.g. ``tcp://10.0.0.5:8786``), else a local cluster. ray:
    ``ray.init(address=scheduler)`` unless ray is already initialised (``None``: a local
    one), with ray's joblib backend registered. Other backends need nothing.
    """
    check_joblib_backend(backend, scheduler)
    if backend == "dask":
        from distributed import Client, get_client

        try:
            get_client()
            ready = True
        except ValueError:  # no client yet: make one
            ready = False
        if ready:
            yield
            return
        try:
            client = Client(scheduler, timeout="10s") if scheduler else Client()
        except OSError as exc:
            raise ConfigError(
                f"--scheduler: cannot reach the dask scheduler at {scheduler}: {exc}"
            ) from None
        with client:
            yield
    elif backend == "ray":
        import ray
        from ray.util.joblib import register_ray

        register_ray()
        if not ray.is_initialized():
            try:
                ray.init(address=scheduler)
            except ConnectionError as exc:
                raise ConfigError(
                    f"--scheduler: cannot reach the ray cluster at {scheduler}: {exc}"
                ) from None
        yield
    else:
        yield


def run_sweep(config: BenchConfig, combos: list[dict] | None = None) -> list[dict]:
    """Run the accuracy/safety sweep in parallel with joblib, on ``config.joblib_backend``
    (see :func:`cluster` for dask and ray)."""
    from joblib import Parallel, delayed, parallel_backend

    combos = combos if combos is not None else sweep_combos(config.sweep_starts)
    with (
        cluster(config.joblib_backend, config.scheduler),
        parallel_backend(config.joblib_backend, n_jobs=config.jobs),
    ):
        return Parallel()(delayed(_sweep_job)(c) for c in combos)


# --------------------------------------------------------------------------- report
def machine_info() -> dict[str, str]:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    info = {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "os": platform.platform(),
    }
    for pkg in (
        "qpik",
        "numpy",
        "scipy",
        "numba",
        "mujoco",
        "mink",
        "qpsolvers",
        "daqp",
        "osqp",
        "proxsuite",
        "clarabel",
        "piqp",
        "highspy",
    ):
        with contextlib.suppress(metadata.PackageNotFoundError):
            info[pkg] = metadata.version(pkg)
    return info


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v:
            return "-"
        return f"{v:.3g}" if abs(v) < 1e-2 or abs(v) >= 1e4 else f"{v:.2f}"
    return "-" if v is None else str(v)


def markdown_table(rows: list[dict], columns: Sequence[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row.get(c)) for c in columns) + " |")
    return "\n".join(lines)


LATENCY_COLUMNS = [
    "case", "status", "step_median_us", "step_p95_us", "step_p99_us", "solve_median_us",
    "ratio_to_dls", "max_e_pos_mm", "rms_e_pos_mm", "max_e_ori_deg", "e_pos_near_singularity_mm",
    "max_joint_speed", "position_violation_steps", "velocity_violation_steps",
    "qp_rel_diff_median", "qp_rel_diff_max", "qp_fallback_steps",
]  # fmt: skip
SWEEP_COLUMNS = [
    "robot", "task", "start", "law", "resolver", "status", "max_e_pos_mm", "rms_e_pos_mm",
    "max_e_ori_deg", "max_joint_speed", "position_violation_steps", "velocity_violation_steps",
    "qp_fallback_steps",
]  # fmt: skip


def _write_csv(rows: list[dict], columns: Sequence[str], path: Path) -> None:
    import csv

    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _plots(latency: list[dict], runners_ns: dict[str, np.ndarray], out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    main = [k for k in runners_ns if not k.startswith("chain") and "[" not in k]
    if main:
        fig, ax = plt.subplots(figsize=(10, 0.32 * len(main) + 1.5))
        ax.boxplot([runners_ns[k] / 1e3 for k in main], vert=False, showfliers=False)
        ax.set_yticks(range(1, len(main) + 1), main, fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("whole control step [us] (log)")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / "latency_boxplot.png", dpi=110)
        plt.close(fig)
        written.append(out / "latency_boxplot.png")
    scaling = [
        r
        for r in latency
        if r.get("status") == "ok" and (r["group"] == "scaling" or r["robot"] in ("ur10", "sawyer"))
    ]
    methods = {
        "dls": " dls",
        "pinv": (" pinv", " inverse"),
        "qp daqp": " qp daqp",
        "qp proxqp": " qp proxqp",
    }
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, suffix in methods.items():
        pts = sorted(
            (_joints(r["robot"]), r["step_median_us"])
            for r in scaling
            if r["case"].endswith(suffix)
        )
        if pts:
            ax.plot(*zip(*pts, strict=True), "o-", label=name)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("joints")
    ax.set_ylabel("median control step [us]")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)
    plt.close(fig)
    written.append(out / "scaling.png")
    return written


def targets(latency: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Issue 5's goals against the measured rows: one row per goal, with the measured
    value and whether it is met (None where the run lacks the cases)."""
    rows = {r["case"]: r for r in latency if r.get("status") == "ok"}

    def value(case: str, key: str) -> float | None:
        return rows[case].get(key) if case in rows else None

    qp, cf = value("ur10 qp daqp", "step_median_us"), value("ur10 inverse", "step_median_us")
    mink = value("ur10 mink.solve_ik baseline", "step_median_us")
    via = value("ur10 qp daqp via qpsolvers", "step_median_us")
    out: list[dict[str, Any]] = []

    def goal(name: str, measured: float | None, target: str, met: bool | None) -> None:
        out.append({"goal": name, "measured": measured, "target": target, "met": met})

    goal("UR10 QP step, DAQP direct, median [us]", qp, "<= 12", None if qp is None else qp <= 12)
    ratio = None if qp is None or mink is None else mink / qp
    goal("mink.solve_ik step / QP step", ratio, ">= 6", None if ratio is None else ratio >= 6)
    goal("UR10 closed-form step (J^-1), median [us]", cf, "<= 8", None if cf is None else cf <= 8)
    rel = value("ur10 qp daqp", "qp_rel_diff_max")
    goal("UR10 QP vs closed form, max relative difference", rel, "<= 1e-11",
         None if rel is None else rel <= 1e-11)  # fmt: skip
    for solver in ("osqp", "proxqp"):
        worst = [value(f"{r} qp {solver}", "qp_rel_diff_max") for r in ("ur10", "sawyer")]
        worst = [w for w in worst if w is not None]
        top = max(worst) if worst else None
        goal(f"{solver} vs closed form, max relative difference (both robots)", top, "<= 1e-6",
             None if top is None else top <= 1e-6)  # fmt: skip
    overhead = None if via is None or qp is None else via - qp
    goal("qpsolvers path over the direct DAQP call [us per step]", overhead, "reported", None)
    return out


def _met(met: bool | None) -> str:
    return "-" if met is None else ("yes" if met else "NO")


def _joints(robot: str) -> int:
    return {"ur10": 6, "sawyer": 7}.get(robot) or int(robot[5:])


def run_bench(
    out: Path,
    config: BenchConfig,
    command: str,
    sweep: bool = True,
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """The whole benchmark; writes CSV, Markdown, plots and ``report.md`` into ``out``.

    With the sweep on a cluster backend, the cluster is connected first, so that a bad
    backend or an unreachable scheduler is an error before the minute of latency runs.
    """
    with cluster(config.joblib_backend, config.scheduler) if sweep else contextlib.nullcontext():
        return _run_bench(out, config, command, sweep, progress)


def _run_bench(out, config, command, sweep, progress) -> dict[str, Any]:
    out.mkdir(parents=True, exist_ok=True)
    cases = default_cases(quick=config.steps < 4000) + scaling_cases(config.chains)

    def prog(stage: str):
        return None if progress is None else (lambda k, n: progress(stage, k, n))

    raw: dict[str, np.ndarray] = {}  # step times for the box plot
    latency_rows = run_latency(cases, config, progress=prog("latency"), raw=raw)
    parts = breakdown()
    goals = targets(latency_rows)
    sweep_rows = run_sweep(config) if sweep else []
    _write_csv(
        latency_rows,
        [
            "robot",
            "group",
            *LATENCY_COLUMNS,
            "solve_p95_us",
            "solve_p99_us",
            "qp_limited_steps",
            "qp_failed_steps",
            "max_cond",
            "position_violation_worst",
            "velocity_violation_worst",
            "rms_e_ori_deg",
        ],
        out / "latency.csv",
    )
    if sweep_rows:
        _write_csv(sweep_rows, SWEEP_COLUMNS + ["guess"], out / "sweep.csv")
    plots = _plots(latency_rows, raw, out)
    info = machine_info()
    report = _report(latency_rows, sweep_rows, parts, info, command, config, goals)
    (out / "report.md").write_text(report)
    (out / "results.json").write_text(
        json.dumps(
            {
                "machine": info,
                "targets": goals,
                "latency": latency_rows,
                "breakdown": parts,
                "sweep": sweep_rows,
            },
            indent=1,
            default=str,
        )
    )
    return {
        "latency": latency_rows,
        "sweep": sweep_rows,
        "breakdown": parts,
        "targets": goals,
        "plots": plots,
        "report": out / "report.md",
    }


def _report(latency, sweep, parts, info, command, config, goals=()) -> str:
    main = [r for r in latency if r["group"] == "main"]
    cons = [r for r in latency if r["group"] == "constraints"]
    scal = [
        r
        for r in latency
        if r["group"] == "scaling"
        or (
            r["group"] == "main"
            and r["case"].split(" ", 1)[1] in ("dls", "inverse", "pinv", "qp daqp", "qp proxqp")
        )
    ]
    lines = [
        "# qpik benchmark results",
        "",
        f"Command: `{command}`",
        "",
        "Machine: " + ", ".join(f"{k} {v}" for k, v in info.items()),
        "",
        f"{config.steps} control steps per case (the seed path at about 1 kHz, dt = 0.996 ms; "
        f"synthetic chains: a 0.05 m square at 1 kHz), the first {config.warmup} left out of the "
        "latency statistics; all cases interleaved in one process, round robin in blocks of "
        f"{config.block} steps (so that drift hits every case alike while each case's data stays "
        "in cache for its block, as in a servo loop running one controller). `step` is the "
        "whole control step (kinematics, law, resolver, finiteness check, integration), `solve` "
        "the resolver alone; `ratio_to_dls` divides by the closed-form DLS step of the same robot "
        "from the same loop. Accuracy and safety are over all steps of the same runs. "
        "`qp_rel_diff_*`: QP vs closed form of the same law, over steps where no bound is active.",
        "",
        "## Targets (issue 5), from the rows below",
        "",
        markdown_table(
            [{**g, "met": _met(g["met"])} for g in goals], ["goal", "measured", "target", "met"]
        ),
        "",
        "## Latency, accuracy, safety, agreement",
        "",
        markdown_table(main, LATENCY_COLUMNS),
        "",
        "## Cost against the number of constraints (UR10, QP with DAQP)",
        "",
        markdown_table(
            cons, ["case", "step_median_us", "step_p95_us", "solve_median_us", "qp_limited_steps"]
        ),
        "",
        "## Cost against the number of joints",
        "",
        markdown_table(
            scal,
            ["case", "status", "step_median_us", "step_p95_us", "solve_median_us", "max_e_pos_mm"],
        ),
        "",
        "![latency](latency_boxplot.png) ![scaling](scaling.png)",
        "",
        "## Where the time goes (UR10, one step, median of 5000 calls per part)",
        "",
        markdown_table(parts, ["resolver", "part", "median_us"]),
        "",
        "Parts are timed alone, back to back, so they run warmer than inside the interleaved "
        "loop above and do not add up to it exactly. The QP step is about a dozen calls from "
        "Python into compiled code: three into MuJoCo for the kinematics, two for the "
        "orientation and the Jacobian, three numba kernels (the law's errors and v, the "
        "bounds, the clip into the bounds), two into DAQP's C library and the integration. "
        "Each costs 0.2 to 0.7 us, mostly call overhead around little arithmetic on these "
        "6-vectors; the daqp package's own wrapper would add about 1.5 us (daqp.Model) to "
        "2.5 us (daqp.solve) per step. Where the next microseconds are: in those calls "
        "themselves (a step that called MuJoCo's and DAQP's C functions from one compiled "
        "kernel would be one call from Python instead of about twelve), and, for the QP's "
        "DLS twin and weighted nullspace, in the Hessian J^T J + (lambda^2 + w) I that DAQP "
        "refactors every step (the equality-task twin keeps H = I).",
        "",
    ]
    if sweep:
        lines += [
            "## Accuracy and safety sweep (whole tasks, parallel through joblib)",
            "",
            markdown_table(sweep, SWEEP_COLUMNS),
            "",
        ]
    return "\n".join(lines)
