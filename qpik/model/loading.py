"""A robot's model file loaded: MJCF or URDF into a ``mujoco.MjSpec`` (a tool frame and
obstacles added), its errors in one line, and the robots shipped in ``robots/``."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco

from qpik.errors import RobotModelError
from qpik.paths import data_dir

__all__ = [
    "BUILTIN_ROBOTS",
    "FRAME_SITE",
    "RobotSpec",
    "builtin_robot_path",
    "load_spec",
    "model_error",
]

#: The site qpik adds for ``frame=(body, offset)``.
FRAME_SITE = "qpik_tool"


def load_spec(
    path: Path,
    frame: tuple[str, tuple[float, float, float]] | None = None,
    obstacles: Sequence = (),
    packages: dict[str, Path] | None = None,
    warnings: list[str] | None = None,
):
    """The model file (MJCF or URDF) as a ``mujoco.MjSpec``, with the site
    :data:`FRAME_SITE` added at ``frame = (body, offset [m])`` if given, and the
    :class:`~qpik.model.collision.Obstacle` geoms in its world body. A URDF's meshes are
    resolved as ROS resolves them (``package://``, ``packages``: NAME -> folder), see
    :func:`qpik.model.urdf.prepare_urdf`; what it drops is appended to ``warnings``.

    Raises:
        RobotModelError: The file does not parse, a mesh or package is missing, or the
            body does not exist.
        ConfigError: An obstacle is malformed or its name is taken.
    """
    try:
        if path.suffix.lower() == ".urdf":
            from qpik.model.urdf import prepare_urdf

            text, dropped = prepare_urdf(path, packages)
            if warnings is not None:
                warnings.extend(dropped)
            spec = mujoco.MjSpec.from_string(text)
        else:
            spec = mujoco.MjSpec.from_file(str(path))
    except ValueError as exc:  # MuJoCo's parse errors
        raise model_error(path, exc) from None
    if frame is not None:
        body_name, offset = frame
        body = spec.body(body_name)
        if body is None:
            names = [b.name for b in spec.bodies if b.name]
            raise RobotModelError(
                f"robot.frame.body: the model has no body {body_name!r}; its bodies are: "
                f"{', '.join(names) or 'none'}"
            )
        body.add_site(name=FRAME_SITE, pos=list(offset))
    if obstacles:
        from qpik.model.obstacles import add_obstacles

        add_obstacles(spec, obstacles)
    return spec


def model_error(path: Path, exc: Exception) -> RobotModelError:
    """MuJoCo's parse or compile error as one line (a floating joint it cannot place said
    in qpik's words)."""
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else "compile error"
    if "free joint can only be used on top level" in first:
        first = (
            "a floating joint below the root link: qpik controls fixed-base arms; fix the "
            "base (drop the floating joint)"
        )
    return RobotModelError(f"cannot load robot model {path}: {first}")


@dataclass(frozen=True)
class RobotSpec:
    """A robot shipped in ``robots/``: its model file and end-effector site, and the
    sites of its other chains whose joints it also controls (a two-arm model's)."""

    name: str
    file: str
    site: str
    description: str
    chains: tuple[str, ...] = ()


BUILTIN_ROBOTS: dict[str, RobotSpec] = {
    "ur10": RobotSpec("ur10", "ur10.xml", "tool0", "Universal Robots UR10 (CB series), 6 joints"),
    "fr3": RobotSpec(
        "fr3", "fr3.xml", "fr3_hand_tcp", "Franka Research 3, 7 joints, hand TCP (libfranka's EE)"
    ),
    "panda": RobotSpec(
        "panda", "panda.xml", "panda_hand_tcp", "Franka Emika Panda, 7 joints, hand TCP"
    ),
    "sawyer": RobotSpec(
        "sawyer", "sawyer.xml", "right_hand", "Rethink Sawyer, 7 joints (redundant)"
    ),
    "dual_ur10": RobotSpec(
        "dual_ur10",
        "dual_ur10.xml",
        "left_tool0",
        "Two UR10s on one base, 1.2 m apart, 12 joints (tools left_tool0, right_tool0)",
        chains=("right_tool0",),
    ),
}


def builtin_robot_path(name: str) -> Path:
    """Path of a robot model shipped in ``robots/``."""
    return data_dir("robots") / BUILTIN_ROBOTS[name].file
