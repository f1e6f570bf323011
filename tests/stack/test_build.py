"""Task files with tasks: and constraints:, from YAML to a run: one-line errors that name
the field, the README's example, and the recording."""

from __future__ import annotations

import numpy as np
import pytest

from qpik import ConfigError
from qpik.config import read_task_dict
from qpik.paths import data_dir
from qpik.task import load_task


def _base() -> dict:
    return read_task_dict(data_dir("tasks") / "sawyer_stack_qp.yaml")


def _with(**fields) -> dict:
    data = _base()
    data.update(fields)
    return data


ELBOW = {
    "name": "elbow",
    "type": "frame",
    "frame": {"body": "right_l3"},
    "target": "start",
    "law": {"name": "quaternion", "mask": [0, 0, 1, 0, 0, 0]},
    "priority": 1,
}


LOOK = {
    "name": "elbow",
    "type": "look_at",
    "frame": {"body": "right_l3"},
    "at": [0.5, 0.0, 0.2],
    "priority": 1,
}
TRACK = {"type": "waypoints", "waypoints": [{"position": [0.3, 0.2, 0.5]}], "duration": 1.0}


@pytest.mark.parametrize(
    "fields,match",
    [
        (
            {"tasks": [{**ELBOW, "frame": {"body": "right_l9"}}]},
            r"tasks\.elbow\.frame\.body: the robot's model has no body 'right_l9'; its bodies are: "
            r"right_arm_base_link",
        ),
        ({"tasks": [ELBOW, ELBOW]}, "tasks: two tasks named 'elbow'"),
        (
            {"tasks": [{"name": "a", "type": "frame"}, {"name": "b", "type": "frame"}]},
            "one frame task follows the path, got 2",
        ),
        (
            {"tasks": [{"name": "a", "type": "frame", "frame": {"body": "right_l3"}}]},
            r"tasks\.a\.frame: the task on the path is the tool's",
        ),
        (
            {"tasks": [{"name": "p", "type": "posture", "target": [0.0, 1.0]}]},
            r"tasks\.p\.target: needs 7 joint positions",
        ),
        (
            {"tasks": [{"name": "p", "type": "posture", "joint_weights": {"elbow": 1.0}}]},
            r"tasks\.p\.joint_weights: unknown joint 'elbow'; the robot's joints are right_j0",
        ),
        ({"tasks": [{"name": "p", "type": "postures"}]}, r"tasks\.0"),
        (
            {"tasks": [ELBOW], "constraints": [{"type": "frozen_joints", "joints": ["j9"]}]},
            r"constraints\[0\]\.joints: unknown joint 'j9'",
        ),
        (
            {"tasks": [ELBOW], "constraints": [{"type": "linear", "A": [[1, 0]], "b": [1.0]}]},
            r"constraints\[0\]: linear: A must be p rows of 7 values",
        ),
        (
            {"tasks": [ELBOW], "constraints": [{"type": "linear", "A": [[1] * 7], "b": [-1.0]}]},
            r"constraints\.0\.linear\.b\.0",
        ),
        (
            {"tasks": [ELBOW], "constraints": [{"type": "collision"}]},
            "constraints: collision needs a collision: block",
        ),
        (
            {"tasks": None, "constraints": [{"type": "joint_limits"}]},
            "constraints: go with a tasks: list",
        ),
        (
            {
                "tasks": [ELBOW],
                "resolver": {"name": "pinv"},
                "constraints": [{"type": "joint_limits"}],
            },
            r"a closed-form resolver \(pinv\) keeps no constraint",
        ),
        (
            {
                "tasks": [ELBOW],
                "resolver": {"name": "qp", "nullspace": {"objective": "manipulability"}},
            },
            "give the objective as a task",
        ),
        (
            {"tasks": [{**ELBOW, "frame": {"body": "right_l3", "site": "right_hand"}}]},
            "give exactly one of site or body",
        ),
        (
            {"tasks": [{**ELBOW, "target": {**TRACK, "dt": 0.001}}]},
            r"tasks\.elbow\.target\.dt: a task's path runs at the run's period, 0\.0487805 s",
        ),
        (
            {"tasks": [{**LOOK, "axis": [0.0, 0.0, 0.0]}]},
            r"tasks\.elbow: axis must be 3 finite values, not zero",
        ),
        (
            {"tasks": [{**LOOK, "at": {"body": "right_l3"}}]},
            r"tasks\.elbow\.at: a frame cannot look at itself",
        ),
        (
            {"tasks": [{**LOOK, "at": {"body": "right_l9"}}]},
            r"tasks\.elbow\.at\.body: the robot's model has no body 'right_l9'",
        ),
        (
            {"tasks": [{**ELBOW, "mask_axes": "local", "law": {"name": "quaternion"}}]},
            r"tasks\.elbow\.mask_axes: local needs a law\.mask",
        ),
        (
            {
                "tasks": [
                    {
                        **ELBOW,
                        "mask_axes": "local",
                        "law": {"name": "euler", "mask": [1, 1, 1, 0, 0, 0]},
                    }
                ]
            },
            r"tasks\.elbow\.mask_axes: a mask in the frame's axes needs a law on world rows",
        ),
        (
            {"tasks": [{**ELBOW, "target": {**TRACK, "timing": "adaptive"}}]},
            r"tasks\.elbow\.target\.timing: a task's own path runs on the fixed clock",
        ),
    ],
)
def test_bad_stacks_are_one_line_naming_the_field(fields, match):
    """Each mistake is one ConfigError line that names the field and the cause."""
    with pytest.raises(ConfigError, match=match) as info:
        load_task(_with(**fields))
    assert "\n" not in str(info.value)


def test_the_readme_example_runs_within_its_constraints():
    """The README's stack (tool on the path, elbow height, posture; joint limits, a frozen
    joint and a linear row): every command keeps the frozen joint still, the row and the
    velocity limits, and the elbow holds its height within 1 mm."""
    data = _with(
        constraints=[
            {"type": "joint_limits", "position": True, "velocity": True},
            {"type": "frozen_joints", "joints": ["right_j6"]},
            {"type": "linear", "A": [[1, 1, 0, 0, 0, 0, 0]], "b": [0.5]},
        ]
    )
    task = load_task(data)
    results = task.run()
    qd = results.qd
    assert np.all(qd[:, 6] == 0.0)
    assert np.all(qd[:, 0] + qd[:, 1] <= 0.5 + 1e-9)
    assert np.all(np.abs(qd) <= task.robot.v_max + 1e-12)
    summary = results.summary()
    assert summary["qp"]["tasks"]["elbow"]["max_e_pos"] < 1e-3
    assert set(summary["qp"]["tasks"]) == {"tool", "elbow", "posture"}


def test_without_a_path_task_the_law_on_the_tool_is_added_first():
    """tasks: with no task on the path: a task 'tool' from law: at priority 0, first."""
    task = load_task(_with(tasks=[ELBOW]))
    names = [(t.name, t.priority) for t in task.controller.tasks]
    assert names == [("tool", 0), ("elbow", 1)]


def test_a_closed_form_stack_runs_as_pinv():
    """resolver pinv with tasks: the task-priority pseudoinverse alone, no QP; the run's
    commands equal the QP run's where the QP had no bound active (same steps)."""
    cf = load_task(_with(resolver={"name": "pinv"}, constraints=None)).run()
    qp = load_task(
        _with(constraints=[{"type": "joint_limits", "position": False, "velocity": False}])
    ).run()
    np.testing.assert_allclose(cf.qd, qp.qd, atol=1e-8 * np.abs(cf.qd).max())


def test_the_objective_task_reproduces_sawyer_seed_qp():
    """sawyer_seed_qp (QP, strict + manipulability, Eq. 6) is built as the stack of a tool
    at 0 and the objective at 1: written out so, it gives the same commands over the whole
    run (1e-8 relative), both without bounds."""
    free = {"resolver.limits": {"position": False, "velocity": False}}
    single = load_task("sawyer_seed_qp", free).run()
    data = read_task_dict(data_dir("tasks") / "sawyer_seed_qp.yaml")
    data["resolver"]["limits"] = free["resolver.limits"]
    del data["resolver"]["nullspace"], data["resolver"]["priority"]
    data["tasks"] = [
        {
            "name": "w",
            "type": "objective",
            "objective": "manipulability",
            "gain": 50.0,
            "priority": 1,
        }
    ]
    stack = load_task(data).run()
    np.testing.assert_allclose(stack.qd, single.qd, atol=1e-8 * np.abs(single.qd).max())


def test_inverse_as_a_stack_of_one_is_eq4():
    """``resolver: inverse`` (Eq. 4 as a stack of one): on the UR10's seed task every
    command is ``J^-1 v`` of its step's problem (1e-10 relative); a stack whose rows are
    not as many as the joints (the Sawyer's 6 rows on 7 joints) is one line naming
    resolver.name; and a step where the Jacobian loses rank (the UR10 at its home pose,
    wrist and shoulder singular) is refused."""
    from qpik.errors import SingularConfiguration
    from qpik.reference import Sample

    data = read_task_dict(data_dir("tasks") / "ur10_seed.yaml")
    data["resolver"] = {"name": "inverse"}
    one = {**data, "tasks": [{"name": "tool", "type": "frame", "target": "path"}]}
    task = load_task(one)
    c, ref = task.controller, task.reference
    q = task.q0.copy()
    for k in range(0, len(ref), 25):
        qd = c.step(q, ref.sample(k)).copy()
        J, v = c.last_problem.J, c.last_problem.v
        np.testing.assert_allclose(qd, np.linalg.solve(J, v), rtol=1e-10, atol=1e-12)
        q = q + qd * ref.dt * 25
    sawyer = read_task_dict(data_dir("tasks") / "sawyer_seed.yaml")
    sawyer["resolver"] = {"name": "inverse"}
    sawyer["tasks"] = one["tasks"]
    with pytest.raises(ConfigError, match="resolver.name: 'inverse' needs as many task rows"):
        load_task(sawyer)
    controller = load_task(one).controller
    robot = controller.robot
    q = np.zeros(robot.n)  # every joint at 0: the UR10 stretched out, rank 5
    robot.update(q)
    assert np.linalg.matrix_rank(robot.jacobian()) < 6
    with pytest.raises(SingularConfiguration, match="'inverse'"):
        controller.step(q, Sample.from_pose(robot.position, robot.quat(), np.zeros(6)))


def test_a_stack_through_mink_is_the_stack_through_daqp():
    """``resolver.backend: mink`` on a stack: each level's QP through ``mink.solve_ik``
    (its equality rows a mink task, its box a limit). sawyer_stack_qp's three levels give
    DAQP's commands (1e-12 relative, 14 steps limited)."""
    data = read_task_dict(data_dir("tasks") / "sawyer_stack_qp.yaml")
    daqp = load_task(data).run()
    data["resolver"]["backend"] = "mink"
    mink = load_task(data).run()
    assert mink.summary()["qp"]["status_counts"]["limited"] >= 10
    np.testing.assert_allclose(mink.qd, daqp.qd, atol=1e-12 * np.abs(daqp.qd).max())


def test_a_weighted_nullspace_is_the_objective_task_beside_the_tool():
    """sawyer_seed_qp in the weighted form (``priority: weighted``, ``weight: 0.01``: one
    QP ``||J x - v||^2 + w ||x - q0_dot||^2`` in the box, as mink and pink weigh a posture)
    is built as the stack of one level, the tool and the objective task of weight 0.01,
    written out: the same commands (1e-12 relative), bounds binding on some steps."""
    data = read_task_dict(data_dir("tasks") / "sawyer_seed_qp.yaml")
    rc = data["resolver"]
    rc["priority"], rc["weight"] = "weighted", 0.01
    single = load_task(data).run()
    assert single.summary()["qp"]["status_counts"]["limited"] > 0
    ns = rc.pop("nullspace")
    del rc["priority"], rc["weight"]
    objective = {"name": "w", "type": "objective", "objective": ns["objective"]}
    objective.update(gain=ns["gain"], priority=0, weight=0.01)
    data["tasks"] = [{"name": "tool", "type": "frame", "target": "path"}, objective]
    stack = load_task(data).run()
    np.testing.assert_allclose(stack.qd, single.qd, atol=1e-12 * np.abs(single.qd).max())


def test_a_service_file_takes_tasks_but_not_a_path_of_a_tasks_own():
    """qpik serve runs a stack (its requests move the path task, the others hold their
    targets: tests/service/test_service_stack.py); a task with a path of its own needs the
    run's clock, so a service file with one is one line naming the task."""
    from qpik.service.spec import load_service

    data = read_task_dict(data_dir("services") / "ur10.yaml")
    data["tasks"] = [{"name": "p", "type": "posture", "priority": 1}]
    spec = load_service(data)
    spec.check(spec.robot())
    assert [name for name, _ in spec.task_errors] == ["tool", "p"]
    with pytest.raises(ConfigError, match=r"tasks\.right\.target: a service's tasks follow"):
        load_service(read_task_dict(data_dir("tasks") / "dual_ur10_two_paths.yaml"))


def test_the_acceleration_window_holds_between_every_two_commands():
    """joint_limits with an acceleration of 5 rad/s^2: no command differs from the one
    before by more than a dt on any joint (from rest), on the three-level stack."""
    a_max = 5.0  # [rad/s^2]
    data = _with(constraints=[{"type": "joint_limits", "acceleration": a_max}])
    task = load_task(data)
    results = task.run()
    dt = task.reference.dt
    steps = np.diff(np.vstack([np.zeros(task.robot.n), results.qd]), axis=0)
    assert np.max(np.abs(steps)) <= a_max * dt + 1e-9
    assert np.max(np.abs(steps)) > 0.9 * a_max * dt  # the window binds


def test_a_stack_runs_on_the_physics_plant():
    """simulation.type physics (velocity servos with gravity compensation, as a real arm's
    velocity interface has it): the stack drives MuJoCo; the elbow still holds its height
    within 2 mm (0.7 mm measured) and the tool follows to 1 cm (4.8 mm measured)."""
    data = _with(simulation={"type": "physics", "gravity_compensation": True})
    data["reference"]["substeps"] = 10  # 200 Hz control for the servos
    summary = load_task(data).run().summary()
    assert summary["qp"]["tasks"]["elbow"]["max_e_pos"] < 2e-3
    assert summary["max_e_pos"] < 1e-2


def test_a_task_on_its_own_path_follows_it_from_a_start_on_both_paths():
    """dual_ur10_two_paths: the right tool's task has a waypoint path of its own. The start
    places both tools on their paths' first poses (1e-9 m), and the run tracks both: each
    step's right tool is at that step's sample of its own path to 0.2 mm (e' = -K e with
    the path's velocity fed forward), by forward kinematics of the recorded joints."""
    from qpik.model.frames import Frame

    task = load_task("dual_ur10_two_paths")
    right = next(t for t in task.controller.tasks if t.name == "right")
    robot = task.robot
    robot.update(task.q0)
    frame = Frame(robot, site="right_tool0")
    np.testing.assert_allclose(robot.position, task.reference.position[0], atol=1e-9)
    np.testing.assert_allclose(frame.position, right.track.position[0], atol=1e-9)
    results = task.run()
    err = []
    for k, q in enumerate(results.q):
        robot.update(q)
        err.append(
            np.linalg.norm(frame.position - right.track.position[min(k, len(right.track) - 1)])
        )
    assert len(results.q) == len(task.reference) and max(err) < 2e-4
    assert right.track.position[-1].tolist() != right.track.position[len(right.track) // 3].tolist()


def test_a_handover_starts_in_its_grip_and_keeps_it():
    """dual_ur10_handover: the start puts the right tool at the given pose in the left
    tool's axes (0.2 m below it, turned by pi about x: facing it) to 1e-9, and the run keeps
    it there while the left tool moves (relative error under 0.05 mm at every step)."""
    from qpik.model.frames import Frame
    from qpik.model.rotations import quat2mat

    task = load_task("dual_ur10_handover")
    robot = task.robot
    right = Frame(robot, site="right_tool0")
    results = task.run()
    worst = 0.0
    for q in (task.q0, *results.q):
        robot.update(q)
        p_rel = robot.rotation.T @ (right.position - robot.position)
        R_rel = robot.rotation.T @ right.rotation
        worst = max(worst, float(np.linalg.norm(p_rel - [0.0, 0.0, 0.2])))
        if q is task.q0:
            assert worst < 1e-9
            np.testing.assert_allclose(R_rel, quat2mat(np.array([0.0, 1.0, 0, 0])), atol=1e-9)
    assert worst < 5e-5
    moved = np.ptp(np.array([robot.fk(q)[0] for q in results.q[::50]]), axis=0)
    assert moved.max() > 0.1  # [m] the left tool did carry it along


def test_dotted_overrides_name_a_task_of_the_list():
    """``tasks.NAME.field`` sets that task's field (the other tasks unchanged); a name the
    list lacks is one line naming those it has."""
    task = load_task("sawyer_stack_qp", {"tasks.elbow.weight": 4.0, "tasks.posture.gain": 3.0})
    by_name = {t.name: t for t in task.controller.tasks}
    assert by_name["elbow"].weight == 4.0 and by_name["tool"].weight == 1.0
    with pytest.raises(
        ConfigError,
        match=r"tasks\.wrist\.weight: tasks has no item named 'wrist'.*tool, elbow, posture",
    ):
        load_task("sawyer_stack_qp", {"tasks.wrist.weight": 4.0})
