"""Direction scaling of the path task's level (qpik.stack.scaling): the path kept where the
limits bind with a level below, and the stacks it does not apply to refused in one line
(the stack of one's scaled QP: tests/stack/test_one_task_scaling.py)."""

from __future__ import annotations

import pytest

from qpik import ConfigError, load_task
from qpik.config import read_task_dict
from qpik.paths import data_dir

ONE = [{"name": "tool", "type": "frame", "target": "path"}]


def _task(name: str) -> dict:
    return read_task_dict(data_dir("tasks") / f"{name}.yaml")


def test_a_scaled_stack_keeps_the_path_where_the_limits_bind():
    """The Sawyer's tool on the seed path with a posture a level below, its velocities cut
    to 0.3 of the limits: without scaling the tool leaves the path (by 0.25 m); with it,
    and the adaptive clock, it stays within 5 mm and the run takes longer, the posture
    level solved at every step."""
    data = _task("sawyer_seed_qp")
    rc = data["resolver"]
    del rc["nullspace"], rc["priority"]
    rc["limits"] = {**rc.get("limits", {}), "velocity_scale": 0.3}
    data["tasks"] = [*ONE, {"name": "rest", "type": "posture", "priority": 1}]
    unscaled = load_task(data).run().summary()
    rc["scaling"] = "direction"
    data["reference"] = {**(data.get("reference") or {"type": "seed"}), "timing": "adaptive"}
    scaled = load_task(data).run().summary()
    assert unscaled["max_e_pos"] > 0.1  # [m]
    assert scaled["max_e_pos"] < 0.005  # [m]
    timing = scaled["timing"]
    assert timing["path_covered"] == 1.0 and timing["time_lost"] > 1.0  # [s]
    assert timing["min_alpha"] < 0.5 and timing["steps_scaled"] > 50
    rest = scaled["qp"]["levels"][1]["status_counts"]
    assert sum(rest.values()) == scaled["steps"] and "failed" not in rest


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"resolver": {"name": "pinv", "scaling": "direction"}}, "scaling"),
        (
            {"tasks": [*ONE, {"name": "d", "type": "damping", "damping": 0.1}]},
            "resolver.scaling: 'direction' needs the path task's level undamped",
        ),
    ],
)
def test_scaling_where_it_does_not_apply_is_one_line(change, field):
    """Direction scaling on a closed form (scaling is the QP's field), or on a damped path
    level: one line naming it (the task is not built)."""
    data = _task("ur10_seed_scaled_qp")
    data["reference"] = {**data["reference"], "timing": "fixed"}
    data["tasks"] = ONE
    data.update(change)
    with pytest.raises(ConfigError, match=field):
        load_task(data)
