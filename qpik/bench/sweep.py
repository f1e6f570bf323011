"""The accuracy and safety sweep: robots x laws x resolvers x tasks x random starts, whole
tasks run in parallel through joblib (local processes, or a dask or ray cluster)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable

import numpy as np

from qpik.bench.cases import BenchConfig
from qpik.config import read_task_dict
from qpik.errors import ConfigError
from qpik.paths import data_dir

__all__ = ["JOBLIB_BACKENDS", "check_joblib_backend", "cluster", "run_sweep", "sweep_combos"]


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


def run_sweep(
    config: BenchConfig,
    combos: list[dict] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Run the accuracy/safety sweep in parallel with joblib, on ``config.joblib_backend``
    (see :func:`cluster` for dask and ray); ``progress(done, total)`` as rows come in
    (in order)."""
    from joblib import Parallel, delayed, parallel_backend

    combos = combos if combos is not None else sweep_combos(config.sweep_starts)
    rows: list[dict] = []
    with (
        cluster(config.joblib_backend, config.scheduler),
        parallel_backend(config.joblib_backend, n_jobs=config.jobs),
    ):
        for row in Parallel(return_as="generator")(delayed(_sweep_job)(c) for c in combos):
            rows.append(row)
            if progress is not None:
                progress(len(rows), len(combos))
    return rows
