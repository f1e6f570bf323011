"""The benchmark harness behind ``qpik bench``."""

from qpik.bench.harness import *  # noqa: F403
from qpik.bench.harness import __all__  # noqa: F401
