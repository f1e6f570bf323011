"""What a run recorded: the per-step log and the results with their summary."""

from qpik.record.collision import CollisionRecord
from qpik.record.results import Results
from qpik.record.steplog import StepLog

__all__ = ["CollisionRecord", "Results", "StepLog"]
