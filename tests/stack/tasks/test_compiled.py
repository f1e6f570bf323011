"""The stack's compiled rows: the same rows, errors and problems as each task's own
``rows`` (to rounding), Jacobians against finite differences, MuJoCo's quaternion to the
last bit, and the tasks it must leave to Python left there."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robotkit import make_robot, random_q

from qpik import Gains, Robot, SingularConfiguration
from qpik.laws import LAWS
from qpik.laws._kernels import mat_to_quat
from qpik.model.frames import Frame
from qpik.model.objectives import ConditionNumber, JointCentering, Manipulability
from qpik.reference import Reference, Sample
from qpik.stack.controller import StackController
from qpik.stack.resolver import StackResolver
from qpik.stack.tasks import (
    FrameTask,
    HeldFrameTask,
    ObjectiveTask,
    PostureTask,
    RelativeFrameTask,
)
from qpik.stack.tasks.compiled import compilable

DT = 0.01  # [s]


def _sample(robot, rng, scale=0.05):
    """A target near the tool's pose, with a random twist."""
    return Sample.from_pose(
        robot.position + rng.normal(scale=scale, size=3), robot.quat(), rng.normal(size=6) * 0.1
    )


def _law(name, frame, mask=None, gain=4.0):
    return LAWS[name](frame, Gains.of(gain, gain + 1.0), mask=mask)


def _python_rows(resolver, q, sample):
    """Every task's rows through its own ``rows``, weighted as the level weights them."""
    A, b = np.zeros_like(resolver._A), np.zeros_like(resolver._b)
    problems = {}
    for k, level in enumerate(resolver.levels):
        for task, row0, scale in level.placements:
            J, v = task.rows(q, sample)
            rows = slice(resolver._starts[k] + row0, resolver._starts[k] + row0 + task.m)
            A[rows], b[rows] = J * scale[:, None], v * scale
            if isinstance(task, FrameTask):
                p = task.last_problem
                problems[task.name] = (p.J.copy(), p.v.copy(), p.error.copy())
    return A, b, problems


def _sawyer_stack(sawyer, rng):
    """Every compiled form on the Sawyer: the tool (quaternion, its path), an elbow held in
    height (angle-axis, world mask, weighted), a wrist in its own axes (open loop), a held
    site, and a posture with per-joint weights."""
    sawyer.update(random_q(sawyer, rng))
    elbow = Frame(sawyer, body="right_l3")
    wrist = Frame(sawyer, body="right_l5")
    tasks = [
        FrameTask("tool", _law("quaternion", sawyer)),
        HeldFrameTask(
            "elbow", _law("angle_axis", elbow, mask=[0, 0, 1, 1, 0, 0]), priority=1, weight=4.0
        ),
        FrameTask(
            "wrist",
            _law("open_loop", wrist),
            _sample(sawyer, rng),
            priority=1,
            weight=0.5,
            local_mask=[1, 0, 1, 0, 1, 1],
        ),
        HeldFrameTask("hand", _law("quaternion", Frame(sawyer, site=sawyer.site_name)), priority=2),
        PostureTask(
            "posture",
            sawyer.n,
            gain=2.0,
            priority=2,
            weight=1e-2,
            joint_weights=[1, 0, 2, 1, 0.5, 1, 3],
        ),
        FrameTask("euler", _law("euler", wrist), _sample(sawyer, rng), priority=3),
        ObjectiveTask("manipulability", Manipulability(sawyer, 50.0), priority=3),
        ObjectiveTask("centering", JointCentering(sawyer, 3.0), priority=3, weight=0.3),
    ]
    return StackResolver(sawyer, DT, tasks, qp=False)


def test_each_compiled_task_gives_its_own_rows(sawyer, rng):
    """At random joints and targets, the compiled rows of eight tasks (the four laws, a
    world mask, the frame's own axes, held targets, weights, a weighted posture, the
    manipulability gradient of Eq. 10 and joint centering, weighted) equal the rows,
    problems and error norms of each task's ``rows`` to 1e-12."""
    resolver = _sawyer_stack(sawyer, rng)
    assert resolver.compiled is not None
    assert [t.name for t in resolver.compiled.tasks] == [t.name for t in resolver.tasks]
    for task in resolver.tasks:
        task.reset(random_q(sawyer, rng))
    for _ in range(20):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        sample = _sample(sawyer, rng)
        resolver.compiled.run(q, sample)
        A, b = resolver._A.copy(), resolver._b.copy()
        got = {
            t.name: (t.last_problem.J.copy(), t.last_problem.v.copy(), t.last_problem.error.copy())
            for t in resolver.tasks
            if isinstance(t, FrameTask)
        }
        norms = [t.error_norms() for t in resolver.tasks]
        A_py, b_py, problems = _python_rows(resolver, q, sample)
        np.testing.assert_allclose(A, A_py, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b, b_py, rtol=0, atol=1e-12)
        for name, (J, v, e) in problems.items():
            for mine, theirs in zip(got[name], (J, v, e), strict=True):
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)
        np.testing.assert_allclose(norms, [t.error_norms() for t in resolver.tasks], atol=1e-12)


def test_a_track_is_read_at_the_step_and_held_after_its_end():
    """A task on its own track (the right tool of ``dual_ur10_two_paths``) reads sample k,
    the last one after the end, as its ``rows`` do (1e-12)."""
    from qpik.task import load_task

    task = load_task("dual_ur10_two_paths")
    controller = task.controller
    resolver = controller.resolver
    right = next(t for t in resolver.tasks if t.name == "right")
    assert right.track is not None and right in resolver.compiled.tasks
    rng = np.random.default_rng(3)
    for k in (0, 7, len(right.track) - 1, len(right.track) + 50):
        controller.at_step(k)
        q = random_q(task.robot, rng)
        task.robot.update(q)
        sample = task.reference.sample(min(k, len(task.reference) - 1))
        resolver.compiled.run(q, sample)
        A_py, b_py, _ = _python_rows(resolver, q, sample)
        np.testing.assert_allclose(resolver._A, A_py, rtol=0, atol=1e-12)
        np.testing.assert_allclose(resolver._b, b_py, rtol=0, atol=1e-12)


def test_compiled_jacobians_are_the_pose_derivatives(rng):
    """The compiled Jacobian of a body frame and of a site on the two-arm UR10 equals
    central differences of the frame's position [m] and orientation [rad] (1e-6)."""
    robot = make_robot("dual_ur10")
    frames = [Frame(robot, body="right_forearm_link"), Frame(robot, site="left_tool0")]
    tasks = [
        FrameTask(f"f{i}", _law("quaternion", f), _sample(robot, rng), priority=i)
        for i, f in enumerate(frames)
    ]
    resolver = StackResolver(robot, DT, tasks, qp=False)
    h = 1e-6
    for _ in range(3):
        q = random_q(robot, rng)
        robot.update(q)
        resolver.compiled.run(q, Sample.from_pose(np.zeros(3), [1.0, 0, 0, 0]))
        for t, frame in enumerate(frames):
            J = resolver.compiled.jac[0, t]
            for j in range(robot.n):
                dq = np.zeros(robot.n)
                dq[j] = h
                robot.update(q + dq)
                p1, R1 = frame.position.copy(), frame.rotation.copy()
                robot.update(q - dq)
                p0, R0 = frame.position.copy(), frame.rotation.copy()
                np.testing.assert_allclose(J[:3, j], (p1 - p0) / (2 * h), atol=1e-6)
                W = (R1 - R0) / (2 * h) @ ((R1 + R0) / 2).T  # skew(omega)
                np.testing.assert_allclose(J[3:, j], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)
        robot.update(q)


SLIDER = """
<mujoco><worldbody><body name="cart">
  <joint name="rail" type="slide" axis="1 0.5 0" range="-1 1"/>
  <geom type="box" size="0.1 0.1 0.1"/>
  <body name="link" pos="0 0 0.2"><joint name="turn" type="hinge" axis="0 1 1" range="-2 2"/>
    <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.03"/>
    <site name="tip" pos="0.1 0 0.4"/>
  </body>
</body></worldbody></mujoco>
"""


def test_a_slide_joint_is_a_linear_column(tmp_path, rng):
    """A slide joint's column is its axis in position, zero in orientation: the compiled
    rows on a slide-and-hinge chain equal mj_jacSite's rows (1e-12)."""
    path = tmp_path / "slider.xml"
    path.write_text(SLIDER)
    robot = Robot(path, "tip")
    task = FrameTask("tip", _law("quaternion", robot), _sample(robot, rng))
    resolver = StackResolver(robot, DT, [task], qp=False)
    assert resolver.compiled is not None
    for _ in range(5):
        q = rng.uniform(-0.9, 0.9, size=2)
        robot.update(q)
        resolver.compiled.run(q, task.target)
        np.testing.assert_allclose(resolver.compiled.jac[0, 0], robot.jacobian(), atol=1e-12)


def test_the_quaternion_is_mujocos(rng):
    """mat_to_quat is mju_mat2Quat step for step: equal to 1e-15 (a unit quaternion's
    rounding; bit for bit where both compile without fused multiply-adds) on random
    rotations and on rotations near each of its four branches (a half turn about each
    axis)."""
    mats = []
    for _ in range(200):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        mats.append(R)
    for axis in np.eye(3):
        quat = np.array([1e-3, *axis])
        quat /= np.linalg.norm(quat)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat)
        mats.append(R)
    for R in mats:
        mine, theirs = np.zeros(4), np.zeros(4)
        mat_to_quat(R, mine)
        mujoco.mju_mat2Quat(theirs, R)
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-15)


def test_a_singular_angle_axis_task_is_named(ur10):
    """An angle-axis task 90 degrees off its target (L singular, Eq. 18) raises the law's
    error naming the task, and leaves no command."""
    ur10.update(ur10.q_home())
    R = ur10.rotation @ np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # a quarter turn
    target = Sample.from_pose(ur10.position.copy(), rotation=R)
    task = FrameTask("tilt", _law("angle_axis", ur10), target)
    controller = StackController(
        ur10, StackResolver(ur10, DT, [FrameTask("tool", _law("quaternion", ur10)), task])
    )
    with pytest.raises(SingularConfiguration, match="task 'tilt'.*L matrix"):
        controller.step(ur10.q_home(), Sample.from_pose(ur10.position.copy(), ur10.quat()))


def test_the_other_tasks_keep_their_own_rows(sawyer, rng):
    """A relative frame, a subclass with rows of its own and the condition number's
    gradient (Eq. 11, by an SVD) stay in Python,
    beside compiled tasks in the same level, and the level's rows are still theirs."""

    class Scaled(PostureTask):
        def rows(self, q, sample):
            J, v = super().rows(q, sample)
            return J, 0.5 * v

    elbow = Frame(sawyer, body="right_l3")
    tasks = [
        FrameTask("tool", _law("quaternion", sawyer)),
        RelativeFrameTask("rel", sawyer, elbow, Gains.of(1, 1), priority=1),
        Scaled("scaled", sawyer.n, np.zeros(sawyer.n), priority=1),
        ObjectiveTask("cond", ConditionNumber(sawyer, 1.0), priority=2),  # (an SVD's)
    ]
    assert [compilable(t, sawyer) for t in tasks] == [True, False, False, False]
    resolver = StackResolver(sawyer, DT, tasks, qp=False)
    assert resolver.compiled.tasks == tasks[:1]
    q = random_q(sawyer, rng)
    sawyer.update(q)
    sample = _sample(sawyer, rng)
    resolver.compiled.run(q, sample)
    for level in resolver.levels:
        level.assemble(q, sample)
    A_py, b_py, _ = _python_rows(resolver, q, sample)
    np.testing.assert_allclose(resolver._A, A_py, rtol=0, atol=1e-12)
    np.testing.assert_allclose(resolver._b, b_py, rtol=0, atol=1e-12)


_LINK = (
    '<link name="{0}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" '
    'ixy="0" ixz="0" iyz="0"/></inertial></link>'
)
_JOINT = (
    '<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
    '<origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" '
    'effort="10"/>{3}</joint>'
)
#: Two joints and a third that mimics the second (q3 = 0.1 + 0.5 q2).
MIMIC = (
    '<robot name="arm"><link name="base"/>'
    + "".join(_LINK.format(n) for n in "abc")
    + '<link name="tool"/>'
    + _JOINT.format("j1", "base", "a", "")
    + _JOINT.format("j2", "a", "b", "")
    + _JOINT.format("j3", "b", "c", '<mimic joint="j2" multiplier="0.5" offset="0.1"/>')
    + '<joint name="jt" type="fixed"><parent link="c"/><child link="tool"/>'
    '<origin xyz="0 0 0.2"/></joint></robot>'
)


def test_a_robot_with_a_mimic_joint_runs_its_tasks_in_python(tmp_path):
    """A mimic joint folds into its master's column (Robot.reduce_jacobian), which the
    compiled rows do not do: such a robot's tasks keep their own rows."""
    path = tmp_path / "mimic.urdf"
    path.write_text(MIMIC)
    robot = Robot(path, "", frame=("tool", (0.0, 0.0, 0.0)))
    task = FrameTask("tool", _law("quaternion", robot))
    assert not compilable(task, robot)
    assert StackResolver(robot, DT, [task], qp=False).compiled is None


def test_a_service_moving_the_path_to_another_task_holds_the_old_one(sawyer, rng):
    """StackController.address: the task that followed the path holds its pose (its own
    goal in the table), the named one follows the samples, as in Python (1e-12)."""
    elbow = Frame(sawyer, body="right_l3")
    tasks = [
        FrameTask("tool", _law("quaternion", sawyer)),
        HeldFrameTask("elbow", _law("quaternion", elbow), priority=1),
    ]
    controller = StackController(sawyer, StackResolver(sawyer, DT, tasks, qp=False))
    q = random_q(sawyer, rng)
    controller.step(q, _sample(sawyer, rng))
    assert controller.address("elbow")
    for _ in range(3):
        q = random_q(sawyer, rng)
        sawyer.update(q)
        sample = _sample(sawyer, rng)
        controller.resolver.compiled.run(q, sample)
        A_py, b_py, _ = _python_rows(controller.resolver, q, sample)
        np.testing.assert_allclose(controller.resolver._b, b_py, rtol=0, atol=1e-12)
        np.testing.assert_allclose(controller.resolver._A, A_py, rtol=0, atol=1e-12)


def test_a_reference_track_is_packed_as_it_is_read():
    """The packed tracks hold each sample's position, quaternion and twist (Reference's
    own arrays, exactly)."""
    from qpik.task import load_task

    resolver = load_task("dual_ur10_two_paths").controller.resolver
    right = next(t for t in resolver.tasks if t.name == "right")
    track: Reference = right.track
    packed = resolver.compiled.tracks[: len(track)]
    np.testing.assert_array_equal(packed[:, :3], track.position)
    np.testing.assert_array_equal(packed[:, 3:7], track.quat)
    np.testing.assert_array_equal(packed[:, 7:], track.twist)


def test_a_goal_written_into_its_arrays_is_the_next_steps(sawyer, rng):
    """The kernel reads a task's target in place: a user who keeps the Sample and writes
    a new pose into it, or a new posture into ``posture.target``, moves the task at the
    next step, as the Python rows would (1e-12); an odd target (integer arrays) is copied."""
    goal = _sample(sawyer, rng)
    posture = PostureTask("posture", sawyer.n, gain=2.0, priority=1)
    tasks = [FrameTask("tool", _law("quaternion", sawyer), goal), posture]
    resolver = StackResolver(sawyer, DT, tasks, qp=False)
    q = random_q(sawyer, rng)
    for task in tasks:
        task.reset(q)
    for step in range(4):
        sawyer.update(q)
        goal.position[:] = sawyer.position + rng.normal(scale=0.05, size=3)
        posture.target[:] = random_q(sawyer, rng)
        if step == 3:  # (a Sample of integer positions: not readable in place)
            tasks[0].target = Sample(np.array([1, 0, 1]), goal.quat, *goal[2:])
        resolver.compiled.run(q, goal)
        A_py, b_py, _ = _python_rows(resolver, q, goal)
        np.testing.assert_allclose(resolver._b, b_py, rtol=0, atol=1e-12)
        np.testing.assert_allclose(resolver._A, A_py, rtol=0, atol=1e-12)


def test_set_target_copies_and_checks_and_the_rows_follow(sawyer, rng):
    """FrameTask.set_target and PostureTask.set_target copy the goal into the task's own
    buffers after checking it: the next step's compiled rows are the new goal's (equal to
    the Python rows, 1e-12), an array the caller changes afterwards moves nothing, and a
    bad goal (NaN, a zero quaternion, a wrong length) is refused with the last one kept."""
    from qpik.errors import InvalidTarget

    posture = PostureTask("posture", sawyer.n, gain=2.0, priority=1)
    tool = FrameTask("tool", _law("quaternion", sawyer), _sample(sawyer, rng))
    resolver = StackResolver(sawyer, DT, [tool, posture], qp=False)
    q = random_q(sawyer, rng)
    for task in (tool, posture):
        task.reset(q)
    sawyer.update(q)
    p, quat = sawyer.position + rng.normal(scale=0.05, size=3), sawyer.quat()
    q_goal = random_q(sawyer, rng)
    tool.set_target(p, quat)
    posture.set_target(q_goal)
    p_kept, q_kept = p.copy(), q_goal.copy()
    p += 1.0  # the caller's arrays change: the tasks keep their copies
    q_goal += 1.0
    sample = _sample(sawyer, rng)
    resolver.compiled.run(q, sample)
    A, b = resolver._A.copy(), resolver._b.copy()
    np.testing.assert_array_equal(tool.target.position, p_kept)
    np.testing.assert_array_equal(posture.target, q_kept)
    A_py, b_py, _ = _python_rows(resolver, q, sample)
    np.testing.assert_allclose(b, b_py, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A, A_py, rtol=0, atol=1e-12)
    for bad in ((np.full(3, np.nan), quat), (p_kept, np.zeros(4)), (p_kept[:2], quat)):
        with pytest.raises(InvalidTarget):
            tool.set_target(*bad)
    for bad_q in (np.full(sawyer.n, np.nan), q_kept[:3], "home"):
        with pytest.raises(InvalidTarget):
            posture.set_target(bad_q)
    np.testing.assert_array_equal(tool.target.position, p_kept)
    np.testing.assert_array_equal(posture.target, q_kept)
    resolver.compiled.run(q, sample)  # the same goals, the same rows
    np.testing.assert_array_equal(resolver._b, b)
    tool.follow_path()  # and back to the path's sample
    assert tool.follows_path
