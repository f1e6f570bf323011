"""``qpik run`` flags as task overrides: each flag applies to the task's resolver or is
refused, and a bad value is reported under the flag's name."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from qpik.config import read_task_dict
from qpik.errors import ConfigError

__all__ = ["FLAG_FIELDS", "build_overrides", "check_applies", "load_with_flags", "name_the_flag"]

#: Each flag and the task field it sets.
FLAG_FIELDS = {
    "--law": "law.name",
    "--resolver": "resolver.name",
    "--gain": "law.gain",
    "--damping": "resolver.damping",
    "--nullspace": "resolver.nullspace",
    "--nullspace-gain": "resolver.nullspace.gain",
    "--substeps": "reference.substeps",
    "--solver": "resolver.solver",
    "--backend": "resolver.backend",
    "--priority": "resolver.priority",
    "--limits": "resolver.limits",
    "--sim": "simulation.type",
    "--safety": "safety",
    "--plant": "robot.interface",
    "--robot-address": "robot.address",
    "--robot-realtime": "robot.realtime",
}
#: ``--safety``: every feature of the safety filter with MoveIt Servo's values (collision
#: checking only where the task has a collision block: see :func:`check_applies`).
SERVO_SAFETY = {"singularity": True, "velocity": "scale", "joint_limit_margin": 0.1}

#: Resolver flags and the ``resolver:`` field (``ResolverConfig.FIELDS``) the resolver
#: must take for them to apply.
_RESOLVER_OPTION = {
    "--damping": "damping",
    "--nullspace": "nullspace",
    "--nullspace-gain": "nullspace",
    "--solver": "solver",
    "--backend": "backend",
    "--priority": "priority",
    "--limits": "limits",
}


def load_with_flags(path: Path, flags: dict[str, Any]) -> Any:
    """The task at ``path`` with ``qpik run``'s flags applied (None: not given): a
    :class:`~qpik.task.Task`, built, not run.

    Raises:
        QpikError: A flag that does not apply or a value that does not validate, in one
            line under the flag's name.
    """
    from qpik.task import load_task

    overrides = build_overrides(flags)
    overrides.update(check_applies(path, flags))  # after: they refine the flags' fields
    try:
        return load_task(path, overrides)
    except ConfigError as exc:  # a field a flag set: said under the flag's name
        raise ConfigError(name_the_flag(str(exc), flags)) from None


def build_overrides(flags: dict[str, Any]) -> dict[str, Any]:
    """Dotted-field overrides from the flags given (``None``: not given)."""
    out: dict[str, Any] = {}
    given = {k: v for k, v in flags.items() if v is not None}
    for flag, value in given.items():
        field = FLAG_FIELDS[flag]
        if flag == "--nullspace":
            out[field] = None if value == "none" else {"objective": value}
        elif flag == "--nullspace-gain":
            if given.get("--nullspace") in (None, "none"):
                raise ConfigError("--nullspace-gain: needs --nullspace OBJECTIVE")
            out["resolver.nullspace"]["gain"] = value
        elif flag == "--limits":
            out[field] = {"position": value, "velocity": value}
        elif flag == "--plant":
            if value in ("kinematic", "physics"):
                out["simulation.type"] = value
            elif value in ("franka", "ros2"):
                if given.get("--sim") is not None:
                    raise ConfigError(
                        f"--sim: does not apply with --plant {value} (the arm is real, not "
                        "simulated)"
                    )
                out["simulation"] = {}  # the file's simulation block does not apply to an arm
                out[field] = value
            else:
                raise ConfigError(f"--plant: kinematic, physics, franka or ros2, got {value!r}")
        elif flag == "--safety":
            out[field] = {} if not value else dict(SERVO_SAFETY)
        else:
            out[field] = value
    return out


def check_applies(path: Path, flags: dict[str, Any]) -> dict[str, Any]:
    """Refuse flags that do not apply to the task's resolver or reference (never ignore
    them); returns the extra overrides a resolver change needs (a nullspace objective is
    dropped when switching to a resolver without one, unless ``--nullspace`` is given).

    Raises:
        ConfigError: The first flag that does not apply, naming it and why.
    """
    from qpik.config.control import ResolverConfig

    raw = read_task_dict(path)
    rc_raw = raw.get("resolver")
    rc = rc_raw if isinstance(rc_raw, dict) else {}
    name = flags.get("--resolver") or rc.get("name", "pinv")
    fields = ResolverConfig.FIELDS.get(name)
    extra: dict[str, Any] = {}
    if fields is None:
        return extra  # the config reports the unknown name
    for flag, option in _RESOLVER_OPTION.items():
        if flags.get(flag) is not None and option not in fields:
            takes = sorted({f for f, o in _RESOLVER_OPTION.items() if o in fields})
            raise ConfigError(
                f"{flag}: does not apply to resolver {name!r} (it takes "
                f"{', '.join(takes) or 'no options'})"
            )
    if flags.get("--resolver") is not None and "nullspace" not in fields:
        extra["resolver.nullspace"] = None
    if flags.get("--safety") and isinstance(raw.get("collision"), dict):
        extra["safety.collision"] = True  # (Servo checks collisions where it has a scene)
    constraints = raw.get("constraints")
    if flags.get("--limits") is not None and any(
        isinstance(c, dict) and c.get("type") == "joint_limits"
        for c in (constraints if isinstance(constraints, list) else ())
    ):
        raise ConfigError(
            "--limits: the task's stack keeps its joint limits in constraints: joint_limits; "
            "change them there"
        )
    own = _path_task_law(raw)
    for flag in ("--law", "--gain"):
        if flags.get(flag) is not None and own is not None:
            raise ConfigError(
                f"{flag}: the task on the path ({own}) has a law of its own; change tasks.{own}.law"
            )
    ref_raw = raw.get("reference")
    ref = ref_raw if isinstance(ref_raw, dict) else {}
    if flags.get("--substeps") is not None and ref.get("type") != "seed":
        raise ConfigError("--substeps: applies to the seed reference only")
    return extra


def _path_task_law(raw: dict) -> str | None:
    """The name of the stack's task on the path when it has a law of its own (which the
    file's ``law:`` and the law flags do not reach), else None."""
    tasks = raw.get("tasks")
    for t in tasks if isinstance(tasks, list) else ():
        if (
            isinstance(t, dict)
            and t.get("type") == "frame"
            and t.get("target") == "path"
            and t.get("law") is not None
        ):
            return str(t.get("name"))
    return None


def name_the_flag(message: str, flags: dict[str, Any]) -> str:
    """A config error about a field a flag set, reworded under the flag's name: ``task:
    law.gain: Input should be > 0`` becomes ``--gain: Input should be > 0 (law.gain)``.
    An error about the fields together (``resolver: priority 'strict' needs damping 0``)
    names every flag given, so that the line always says which flag to change."""
    given = [f for f, v in flags.items() if v is not None]
    for flag in sorted(given, key=lambda f: -len(FLAG_FIELDS[f])):
        field = FLAG_FIELDS[flag]
        marker = f": {field}"
        at = message.find(marker)
        if at < 0:
            continue
        rest = message[at + len(marker) :]
        if rest[:1] not in (":", "."):
            continue
        detail = rest.lstrip(":. ").split("; ")[0]
        return f"{flag}: {detail} ({field})"
    if not given:
        return message
    detail = message
    for prefix in (": task: ", ": "):  # the file's name and the model's label
        head, sep, tail = detail.partition(prefix)
        if sep and ("/" in head or head.endswith((".yaml", ".yml")) or head == "task"):
            detail = tail
    return f"{', '.join(given)}: {detail}"
