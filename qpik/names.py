"""The names a task file and the command line choose from, without their implementations.

The schema (:mod:`qpik.config`) and the command line's help read these, so that neither
loads the controller (numba, MuJoCo) to validate a file or print a flag's choices. Each
registry (``qpik.laws.LAWS``, ``qpik.resolvers.RESOLVERS``, ...) is checked against its
tuple here by ``tests/test_imports.py``.
"""

from __future__ import annotations

__all__ = [
    "BACKEND_CHOICES",
    "FAILURE_POLICIES",
    "LAW_NAMES",
    "OBJECTIVE_NAMES",
    "PRIORITIES",
    "PROFILE_NAMES",
    "RESOLVER_NAMES",
]

#: ``law.name``: qpik.laws.LAWS.
LAW_NAMES = ("open_loop", "euler", "angle_axis", "quaternion")
#: ``resolver.name``: qpik.resolvers.RESOLVERS.
RESOLVER_NAMES = ("inverse", "pinv", "dls", "qp")
#: ``resolver.nullspace.objective``: qpik.model.objectives.OBJECTIVES.
OBJECTIVE_NAMES = ("manipulability", "condition", "joint_centering")
#: ``reference.profile``: qpik.reference.PROFILES.
PROFILE_NAMES = ("triangular", "trapezoidal", "quintic")
#: ``resolver.backend``: qpik.resolvers.qp.backends.BACKEND_CHOICES.
BACKEND_CHOICES = ("auto", "direct", "qpsolvers", "mink")
#: ``resolver.priority``.
PRIORITIES = ("strict", "weighted")
#: ``resolver.on_failure``.
FAILURE_POLICIES = ("hold", "fallback", "abort")
