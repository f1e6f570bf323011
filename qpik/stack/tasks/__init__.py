"""Tasks of the stack: each gives its rows ``(J_i, v_i)`` for the step (one module a task)."""

from qpik.stack.tasks.base import Task
from qpik.stack.tasks.frame_task import FrameTask, HeldFrameTask
from qpik.stack.tasks.look_at_task import LookAtTask
from qpik.stack.tasks.objective_task import DampingTask, ObjectiveTask
from qpik.stack.tasks.posture_task import PostureTask
from qpik.stack.tasks.relative_frame_task import RelativeFrameTask

__all__ = [
    "TASKS",
    "DampingTask",
    "FrameTask",
    "HeldFrameTask",
    "LookAtTask",
    "ObjectiveTask",
    "PostureTask",
    "RelativeFrameTask",
    "Task",
]

#: Task types by their ``type:`` in a task file.
TASKS: dict[str, type[Task]] = {
    cls.type: cls
    for cls in (FrameTask, RelativeFrameTask, PostureTask, ObjectiveTask, DampingTask, LookAtTask)
}
