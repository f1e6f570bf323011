"""How far from a singularity a Jacobian is: manipulability (Eq. 9) and cond(J)."""

from __future__ import annotations

import numpy as np

__all__ = ["condition_number", "manipulability"]


def manipulability(J: np.ndarray) -> np.ndarray:
    """Yoshikawa's manipulability ``w = sqrt(det(J J^T))`` (Eq. 9, corrected).

    Computed as the product of the singular values; accepts a stack ``(..., m, n)``.
    """
    return np.prod(np.linalg.svd(J, compute_uv=False), axis=-1)


def condition_number(J: np.ndarray) -> np.ndarray:
    """``cond(J) = sigma_max / sigma_min`` (inf at a singularity); stacks allowed."""
    s = np.linalg.svd(J, compute_uv=False)
    with np.errstate(divide="ignore"):
        return s[..., 0] / s[..., -1]
