"""Where the shipped robot models and task configs live.

From a source checkout (``pip install -e .``) they are the top-level ``robots/`` and
``tasks/`` folders; from a wheel they are packaged under ``qpik/_data/``.
"""

from __future__ import annotations

from pathlib import Path

from qpik.errors import ConfigError

__all__ = ["DEFAULT_TASK", "data_dir", "resolve_task", "shipped_tasks"]

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """The folder of shipped ``robots`` or ``tasks``."""
    for candidate in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"qpik's {kind}/ folder is missing from this installation")


#: The task ``qpik run`` runs without an argument.
DEFAULT_TASK = "ur10_seed"


def shipped_tasks() -> list[str]:
    """The names of the shipped tasks."""
    return sorted(p.stem for p in data_dir("tasks").glob("*.yaml"))


def resolve_task(task: str | Path | None) -> Path:
    """A task file: the path itself if it exists, else the shipped task of that name
    (``ur10_seed`` or ``ur10_seed.yaml``), from any working directory; None: the default.

    Raises:
        ConfigError: Neither a file nor a shipped task.
    """
    name = DEFAULT_TASK if task is None else str(task)
    path = Path(name)
    if task is not None and path.is_file():
        return path
    shipped = data_dir("tasks") / (name if name.endswith((".yaml", ".yml")) else f"{name}.yaml")
    if shipped.is_file():
        return shipped
    raise ConfigError(f"task file not found: {name} (shipped tasks: {', '.join(shipped_tasks())})")
