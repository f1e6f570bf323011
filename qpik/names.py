"""The names a task file and the command line choose from, without their implementations.

The schema (:mod:`qpik.config`) and the command line's help read these, so that neither
loads the controller (numba, MuJoCo) to validate a file or print a flag's choices. Each
registry (``qpik.laws.LAWS``, ``qpik.resolvers.RESOLVERS``, ...) is checked against its
tuple here by ``tests/test_imports.py``.
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = [
    "BACKEND_CHOICES",
    "FAILURE_POLICIES",
    "LAW_NAMES",
    "OBJECTIVE_NAMES",
    "PRIORITIES",
    "PROFILE_NAMES",
    "RESOLVER_NAMES",
    "BackendChoice",
    "FailurePolicy",
    "LawName",
    "ObjectiveName",
    "PriorityMode",
    "ProfileName",
    "ResolverName",
]

#: ``law.name``: qpik.laws.LAWS.
LawName = Literal["open_loop", "euler", "angle_axis", "quaternion"]
LAW_NAMES: tuple[str, ...] = get_args(LawName)
#: ``resolver.name``: qpik.resolvers.RESOLVERS.
ResolverName = Literal["inverse", "pinv", "dls", "qp"]
RESOLVER_NAMES: tuple[str, ...] = get_args(ResolverName)
#: ``resolver.nullspace.objective``: qpik.model.objectives.OBJECTIVES.
ObjectiveName = Literal["manipulability", "condition", "joint_centering"]
OBJECTIVE_NAMES: tuple[str, ...] = get_args(ObjectiveName)
#: ``reference.profile``: qpik.reference.PROFILES.
ProfileName = Literal["triangular", "trapezoidal", "quintic"]
PROFILE_NAMES: tuple[str, ...] = get_args(ProfileName)
#: ``resolver.backend``: qpik.resolvers.qp.backends.BACKEND_CHOICES.
BackendChoice = Literal["auto", "direct", "qpsolvers", "mink"]
BACKEND_CHOICES: tuple[str, ...] = get_args(BackendChoice)
#: ``resolver.priority``.
PriorityMode = Literal["strict", "weighted"]
PRIORITIES: tuple[str, ...] = get_args(PriorityMode)
#: ``resolver.on_failure``.
FailurePolicy = Literal["hold", "fallback", "abort"]
FAILURE_POLICIES: tuple[str, ...] = get_args(FailurePolicy)
