"""Where the shipped robot models and task configs live.

From a source checkout (``pip install -e .``) they are the top-level ``robots/`` and
``tasks/`` folders; from a wheel they are packaged under ``qpik/_data/``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["data_dir"]

_PACKAGE = Path(__file__).resolve().parent


def data_dir(kind: str) -> Path:
    """The folder of shipped ``robots`` or ``tasks``."""
    for candidate in (_PACKAGE / "_data" / kind, _PACKAGE.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(f"qpik's {kind}/ folder is missing from this installation")
