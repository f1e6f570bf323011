"""Fixtures of the service tests (see servicekit.py)."""

from servicekit import clients, launch  # noqa: F401 (fixtures)
