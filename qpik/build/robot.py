"""The robot of a task file: its model (MJCF, URDF, a shipped robot), base, frames and chains, the obstacles added to it; a joint vector checked against it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from qpik.config import TaskConfig
from qpik.config.common import _Orientation
from qpik.errors import ConfigError, RobotModelError
from qpik.model.obstacles import Obstacle
from qpik.model.robot import BUILTIN_ROBOTS, Robot, builtin_robot_path
from qpik.model.rotations import eul2quat

__all__ = ["build_obstacles", "build_robot", "joint_vector", "orientation", "task_frames"]


def orientation(o: _Orientation) -> np.ndarray | None:
    """A config's orientation (``quat``, normalised, or ``euler_zyx``) as ``[w, x, y, z]``,
    or None where it gives none."""
    if o.quat is not None:
        q = np.asarray(o.quat, dtype=float)
        return q / np.linalg.norm(q)
    if o.euler_zyx is not None:
        return eul2quat(np.asarray(o.euler_zyx, dtype=float))
    return None


def build_obstacles(cfg: TaskConfig) -> list[Obstacle]:
    """The task's obstacles (collision.obstacles), orientations as ``[w, x, y, z]``."""
    if cfg.collision is None:
        return []
    out = []
    for o in cfg.collision.obstacles:
        q = orientation(o)
        w, x, y, z = (1.0, 0.0, 0.0, 0.0) if q is None else (float(c) for c in q)
        px, py, pz = (float(c) for c in o.position)
        out.append(Obstacle(o.name, o.type, tuple(o.size), (px, py, pz), (w, x, y, z)))
    return out


def task_frames(cfg: TaskConfig) -> dict[str, str]:
    """Every frame (site or body) a task of ``cfg.tasks`` names, in order, once each, with
    the field that names it: the robot controls the joints of their chains too."""
    from qpik.config.stack import TaskFrameConfig

    out: dict[str, str] = {}
    for tc in cfg.tasks or ():
        for name in type(tc).model_fields:
            value = getattr(tc, name)
            if isinstance(value, TaskFrameConfig):
                kind = "site" if value.site is not None else "body"
                frame = value.site if value.site is not None else value.body
                assert frame is not None
                out.setdefault(frame, f"tasks.{tc.name}.{name}.{kind}")
    return out


def _robot(*args: Any, frames: dict[str, str], **kw: Any) -> Robot:
    """``Robot(*args, **kw)``; a task's frame the model lacks named by its task's field."""
    try:
        return Robot(*args, **kw)
    except RobotModelError as exc:
        text = str(exc)
        for frame, field in frames.items():
            if f"no site or body {frame!r}" in text:
                kind = field.rsplit(".", 1)[1]
                sites, _, bodies = text.partition("; its sites are: ")[2].partition(
                    "; its bodies: "
                )
                names, plural = (sites, "sites") if kind == "site" else (bodies, "bodies")
                raise ConfigError(
                    f"{field}: the robot's model has no {kind} {frame!r}; its {plural} are: {names}"
                ) from None
        raise


def build_robot(cfg: TaskConfig, base_dir: Path | None = None) -> Robot:
    """The task's robot, with its base placed, its tool frame and velocity limits; its
    controlled joints ``robot.joints``, else those of the chains to the tool, to
    ``robot.chains`` and to every frame a task names (:func:`task_frames`)."""
    rc = cfg.robot
    base_q = orientation(rc.base)
    base_p = np.asarray(rc.base.position, dtype=float)
    frame = None
    if rc.frame is not None:
        ox, oy, oz = (float(c) for c in rc.frame.offset)
        frame = (rc.frame.body, (ox, oy, oz))
    limits, obstacles = rc.velocity_limits, build_obstacles(cfg)
    frames = task_frames(cfg)
    if rc.model in BUILTIN_ROBOTS:
        spec = BUILTIN_ROBOTS[rc.model]
        chains = [*(spec.chains if rc.chains is None else rc.chains), *frames]
        return _robot(
            builtin_robot_path(rc.model),
            rc.site or spec.site,
            base_p,
            base_q,
            name=spec.name,
            frame=frame,
            velocity_limits=limits,
            obstacles=obstacles,
            chains=chains,
            joints=rc.joints,
            frames=frames,
        )
    path = Path(rc.model)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        raise ConfigError(
            f"robot.model: unknown robot {rc.model!r}: not one of {', '.join(BUILTIN_ROBOTS)} "
            "and no such MJCF or URDF file"
        )
    if rc.site is None and rc.frame is None:
        raise ConfigError(
            "robot.site: required for a robot model file (the end-effector site), or give "
            "robot.frame: {body: NAME, offset: [x, y, z]}"
        )
    packages = None
    if rc.packages is not None:
        packages = {}
        for name, folder in rc.packages.items():
            where = Path(folder).expanduser()
            if not where.is_absolute() and base_dir is not None:
                where = base_dir / where
            if not where.is_dir():
                raise ConfigError(f"robot.packages.{name}: no folder {where}")
            packages[name] = where
    return _robot(
        path,
        rc.site or "",
        base_p,
        base_q,
        packages=packages,
        frame=frame,
        velocity_limits=limits,
        obstacles=obstacles,
        chains=[*(rc.chains or ()), *frames],
        joints=rc.joints,
        frames=frames,
    )


def joint_vector(values: list[float], robot: Robot, field: str) -> np.ndarray:
    if len(values) != robot.n:
        raise ConfigError(
            f"{field}: needs {robot.n} values, one per joint of {robot.name}, got {len(values)}"
        )
    return np.asarray(values, dtype=float)
