"""What the benchmark times: its cases (robot, law, resolver) and their tasks."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from qpik.config import read_task_dict
from qpik.paths import data_dir

__all__ = [
    "COLLISION_SCENES",
    "BenchConfig",
    "Case",
    "chain_task",
    "default_cases",
    "scaling_cases",
    "seed_task",
]


@dataclass(frozen=True)
class Case:
    """One thing to time: a robot, a law, a resolver config (or the mink baseline)."""

    label: str
    robot: str  # ur10 | sawyer | chainN
    law: str = "quaternion"
    resolver: dict = field(default_factory=dict)
    baseline: bool = False  # plain mink.solve_ik (FrameTask + PostureTask + limit)
    # ... and mink's VelocityLimit at the robot's v_max (the QP's joint limits, both kinds)
    baseline_velocity: bool = False
    floor: bool = False  # the least a step costs (qpik.bench.floor): MuJoCo's 3 calls, DAQP
    own_loop: str = ""  # "target" (Target.set) or "from_pose" (Sample.from_pose) per step
    safety: bool = False  # the runtime safety filter (Servo's defaults) after the resolver
    collision: dict | None = None  # a task collision block (obstacles, pairs)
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
        cases.append(
            Case(
                f"{robot} mink.solve_ik + VelocityLimit",
                robot,
                baseline=True,
                baseline_velocity=True,
            )
        )
        cases.append(Case(f"{robot} floor (3 MuJoCo calls + DAQP box QP)", robot, floor=True))
        # The runtime safety filter's cost (singularity check, velocity, margins).
        cases.append(Case(f"{robot} qp daqp + safety", robot, resolver=_qp(), safety=True))
        if square:  # the per-step Python API, as in a user's own loop
            for how in ("target", "from_pose"):
                cases.append(
                    Case(f"{robot} qp daqp, own loop ({how})", robot, resolver=_qp(), own_loop=how)
                )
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
    # The collision rows' cost: 10 pairs (five links against two obstacles), far from the
    # path (the broadphase alone) and near it (rows in the QP most steps).
    for where, scene in COLLISION_SCENES.items():
        cases.append(
            Case(
                f"ur10 qp daqp [10 collision pairs, {where}]",
                "ur10",
                resolver=_qp(),
                collision=scene,
                group="constraints",
            )
        )
        cases.append(
            Case(
                f"ur10 qp daqp + safety [10 collision pairs, {where}]",
                "ur10",
                resolver=_qp(),
                safety=True,
                collision=scene,
                group="constraints",
            )
        )
    return cases


_LINKS = ["upper_arm_geom", "elbow_geom", "forearm_geom", "wrist_1_geom", "wrist_2_geom"]


def _scene(centres: list[list[float]], detection: float) -> dict:
    return {
        "obstacles": [
            {"name": f"obstacle{i}", "type": "sphere", "size": [0.05], "position": c}
            for i, c in enumerate(centres)
        ],
        "pairs": [[_LINKS, "obstacles"]],
        "minimum_distance": 0.01,
        "detection_distance": detection,
    }


#: The benchmark's collision scenes around the UR10's seed path (base at z = 1 m).
COLLISION_SCENES: dict[str, dict] = {
    "far": _scene([[3.0, 3.0, 3.0], [-3.0, 3.0, 3.0]], 0.1),
    "near": _scene([[0.5, 0.0, 1.55], [0.5, 0.0, 0.75]], 0.3),
}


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


def seed_task(robot: str, steps: int) -> dict:
    data = read_task_dict(data_dir("tasks") / f"{robot}_seed.yaml")
    data["reference"]["substeps"] = 49  # the seed path at about 1 kHz (dt = 0.996 ms)
    data["resolver"] = {}
    data["name"] = f"bench_{robot}"
    return data


def chain_task(n: int, folder: Path) -> dict:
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
