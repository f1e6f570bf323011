"""The service as a ROS 2 node (qpik.ros2.face), as a ROS user drives it: ``qpik serve
--ros2`` in its own process, and this test as the other ROS 2 node, on DDS pinned to
loopback. What the service publishes is decoded by rosbags (not by qpik), and the inputs
are bytes rosbags encoded. Times are the loop's: steps (one message each) times dt."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterator

import numpy as np
import pytest
from ros2kit import Tap, decode, encode, next_domain, store, wait_matched
from servicekit import Proc, endpoint, free_port, wait_until

from qpik.ros2 import msgs as m
from qpik.ros2.dds import LOOPBACK_URI, Node, write_raw

pytestmark = pytest.mark.slow

RATE = 500.0  # [Hz]
DT = 1.0 / RATE  # [s]
JOINTS = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
]


class Arm:
    """The running service and this test's ROS 2 node: taps on what the service publishes,
    writers of its inputs, and its Zenoh client (for what only the service can say)."""

    def __init__(self, proc: Proc, port: int) -> None:
        from qpik.client import Client

        self.proc = proc
        self.node = Node("test_node")
        self.joint_states = Tap(self.node, "/joint_states", m.JointState)
        self.pose = Tap(self.node, "/arm/tool_pose", m.PoseStamped)
        self.status = Tap(self.node, "/arm/status", m.Int8)
        self.state = Tap(self.node, "/arm/state", m.DiagnosticStatus)
        self.twist = self.node.writer("/arm/delta_twist_cmds", m.TwistStamped, "t")
        self.jog = self.node.writer("/arm/delta_joint_cmds", m.JointJog, "t")
        self.target = self.node.writer("/arm/pose_target_cmds", m.PoseStamped, "t")
        for entity in (
            self.twist,
            self.jog,
            self.target,
            self.joint_states.reader,
            self.pose.reader,
            self.status.reader,
            self.state.reader,
        ):
            wait_matched(entity, 20.0)
        self.client = Client("arm", [endpoint(port)])

    def send(self, writer, msg, msgtype: str) -> None:
        """A message encoded by rosbags, written as bytes."""
        write_raw(writer, encode(msg, msgtype))

    def close(self) -> None:
        self.client.close()
        for tap in (self.joint_states, self.pose, self.status, self.state):
            tap.close()
        self.node.close()


@pytest.fixture(scope="module")
def arm(tmp_path_factory) -> Iterator[Arm]:
    """``qpik serve --ros2`` (the UR10, kinematic, 500 Hz) in a ROS domain of its own."""
    saved = {k: os.environ.get(k) for k in ("CYCLONEDDS_URI", "ROS_DOMAIN_ID")}
    os.environ["CYCLONEDDS_URI"] = LOOPBACK_URI
    os.environ["ROS_DOMAIN_ID"] = str(next_domain())
    port = free_port()
    proc = Proc(
        [
            "serve",
            "--ros2",
            "--plant",
            "kinematic",
            "--rate",
            str(RATE),
            "--listen",
            endpoint(port),
        ],
        tmp_path_factory.mktemp("face"),
    )
    a = None
    try:
        proc.wait_for("listening")
        a = Arm(proc, port)
        yield a
    finally:
        if a is not None:
            a.close()
        proc.kill()
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _header(frame: str) -> object:
    ts = store().types
    Time, Header = ts["builtin_interfaces/msg/Time"], ts["std_msgs/msg/Header"]
    now = time.time()
    return Header(stamp=Time(sec=int(now), nanosec=int(now % 1 * 1e9)), frame_id=frame)


def _twist(frame: str, linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0)) -> object:
    ts = store().types
    V, Tw, TS = (ts[f"geometry_msgs/msg/{n}"] for n in ("Vector3", "Twist", "TwistStamped"))
    return TS(header=_header(frame), twist=Tw(linear=V(*linear), angular=V(*angular)))


def _hold(arm: Arm) -> None:
    """Stop (through Zenoh: open to every client, and it ends any client's hold on the arm)
    until the arm holds at rest; then the ROS 2 node may command it."""
    arm.client.stop()
    wait_until(lambda: arm.client.status()["mode"] == "hold", 5.0)


def _position(msg) -> np.ndarray:
    p = msg.pose.position
    return np.array([p.x, p.y, p.z])


def test_joint_states_and_the_tool_pose_decode_as_ros_2_messages(arm):
    """Every step's /joint_states (the robot's names, positions, velocities) and
    /arm/tool_pose decode with rosbags; their stamps rise a step apart; at rest they are
    the state the service reports over Zenoh, and the status is Servo's 0."""
    _hold(arm)
    n0 = arm.joint_states.count()
    wait_until(lambda: arm.joint_states.count() > n0 + 100, 10.0)
    js = arm.joint_states.messages()[n0:]
    assert all(list(j.name) == JOINTS for j in js)
    stamps = np.array([j.header.stamp.sec + j.header.stamp.nanosec * 1e-9 for j in js])
    assert np.all(np.diff(stamps) > 0)
    state = arm.client.status()
    np.testing.assert_allclose(js[-1].position, state["q"], atol=1e-12)
    assert len(js[-1].velocity) == 6
    pose = arm.pose.last()
    assert pose.header.frame_id == "base"
    np.testing.assert_allclose(_position(pose), state["position"], atol=1e-12)
    o = pose.pose.orientation
    np.testing.assert_allclose([o.w, o.x, o.y, o.z], state["quat"], atol=1e-12)
    wait_until(lambda: arm.status.count() > 0 and arm.state.count() > 0, 5.0)
    assert arm.status.last().data == 0
    diag = arm.state.last()
    assert diag.level == 0 and {kv.key: kv.value for kv in diag.values}["mode"] == "hold"


def test_a_twist_stream_moves_the_tool_at_its_speed_and_stops_within_the_timeout(arm):
    """A base-frame TwistStamped stream at 100 Hz moves the tool along x at its speed
    (displacement over the loop's steps); after the last twist the arm is at rest within
    Servo's timeout (0.1 s) and its deceleration, in the loop's steps."""
    _hold(arm)
    v = 0.04  # [m/s]
    start = arm.pose.count()
    t_end = time.monotonic() + 1.0
    while time.monotonic() < t_end:
        arm.send(arm.twist, _twist("base", (v, 0.0, 0.0)), "geometry_msgs/msg/TwistStamped")
        time.sleep(0.01)
    last_sent = time.monotonic()
    wait_until(lambda: arm.client.status()["mode"] == "hold", 5.0)
    samples = arm.pose.samples[start:]
    poses = [decode(b, arm.pose.msgtype) for _, b in samples]
    p = np.array([_position(x) for x in poses])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / DT  # [m/s] per step
    moving = np.flatnonzero(speed > 0.5 * v)
    assert len(moving) > 0.5 * RATE, arm.proc.output  # half a second of it at least
    mid = slice(moving[0] + 50, moving[-1] - 50)  # past the start-up, before the stop
    steady = (p[mid.stop] - p[mid.start]) / ((mid.stop - mid.start) * DT)
    np.testing.assert_allclose(steady, [v, 0.0, 0.0], atol=0.02 * v)
    arrivals = np.array([a for a, _ in samples])
    after = np.flatnonzero(arrivals > last_sent)  # the steps after the last twist went out
    still = np.flatnonzero(speed < 1e-6)
    stopped = still[still >= after[0]][0]  # the first step at rest after it
    assert (stopped - after[0]) * DT <= 0.1 + 0.05  # [s] the timeout, deceleration and delivery
    assert "twist stream silent" in arm.client.status()["reason"]


def test_a_pose_target_is_reached_within_1_mm_and_half_a_degree(arm):
    """A PoseStamped target 10 cm away, sent at 10 Hz as Servo's users stream it, is one
    move (its goal never preempted by its own repeats), reached within 1 mm and 0.5 deg."""
    _hold(arm)
    here = arm.client.status()
    goal = np.array(here["position"]) + [0.0, 0.1, -0.05]
    ts = store().types
    P, Q, Pose, PS = (
        ts[f"geometry_msgs/msg/{n}"] for n in ("Point", "Quaternion", "Pose", "PoseStamped")
    )
    w, x, y, z = here["quat"]
    msg = PS(header=_header("base"), pose=Pose(position=P(*goal), orientation=Q(x, y, z, w)))
    deadline = time.monotonic() + 15.0
    ids = set()
    while time.monotonic() < deadline:
        arm.send(arm.target, msg, "geometry_msgs/msg/PoseStamped")
        time.sleep(0.1)
        g = arm.client.status()["goal"]
        if g is not None and g["kind"] == "move":
            ids.add(g["id"])
            if g["status"] == "reached":
                break
    state = arm.client.status()
    assert state["goal"]["status"] == "reached" and len(ids) == 1
    pose = arm.pose.last()
    assert np.linalg.norm(_position(pose) - goal) < 1e-3
    o = pose.pose.orientation
    dot = abs(np.dot([o.w, o.x, o.y, o.z], here["quat"]))
    assert 2 * math.acos(min(1.0, dot)) < math.radians(0.5)
    wait_until(lambda: arm.status.last().data == 7, 5.0)  # Servo's POSE_ACHIEVED


def test_a_joint_jog_moves_only_its_joints(arm):
    """A JointJog stream of the elbow at 0.2 rad/s moves the elbow, and no other joint
    by a bit, then stops when the stream does."""
    _hold(arm)
    start = arm.joint_states.count()
    q0 = np.array(arm.joint_states.last().position)
    ts = store().types
    Jog = ts["control_msgs/msg/JointJog"]
    t_end = time.monotonic() + 0.5
    while time.monotonic() < t_end:
        jog = Jog(
            header=_header(""),
            joint_names=["elbow_joint"],
            displacements=np.zeros(0),
            velocities=np.array([0.2]),
            duration=0.0,
        )
        arm.send(arm.jog, jog, "control_msgs/msg/JointJog")
        time.sleep(0.01)
    wait_until(lambda: arm.client.status()["mode"] == "hold", 5.0)
    q1 = np.array(arm.joint_states.last().position)
    moved = q1 - q0
    assert moved[2] > 0.05  # [rad] 0.2 rad/s for about half a second
    assert np.abs(np.delete(moved, 2)).max() == 0.0
    v = np.array([j.velocity for j in arm.joint_states.messages()[start:]])
    assert np.abs(v[:, 2]).max() == pytest.approx(0.2, rel=1e-6)


def test_bad_messages_are_dropped_with_one_line_each_and_the_service_runs_on(arm):
    """A wrong frame_id, a NaN, a joint the robot lacks, arrays of different lengths and
    displacements: each dropped, one line on the service's output naming the topic and the
    cause, the dropped count in /arm/state, and the arm still holding where it was."""
    _hold(arm)
    before = arm.client.status()["q"]
    ts = store().types
    Jog = ts["control_msgs/msg/JointJog"]
    bad = [
        (
            arm.twist,
            _twist("camera", (0.01, 0.0, 0.0)),
            "geometry_msgs/msg/TwistStamped",
            "header.frame_id 'camera'",
        ),
        (
            arm.twist,
            _twist("base", (math.nan, 0.0, 0.0)),
            "geometry_msgs/msg/TwistStamped",
            "not a finite number",
        ),
        (
            arm.jog,
            Jog(
                header=_header(""),
                joint_names=["elbow"],
                displacements=np.zeros(0),
                velocities=np.array([0.1]),
                duration=0.0,
            ),
            "control_msgs/msg/JointJog",
            "no joint 'elbow'",
        ),
        (
            arm.jog,
            Jog(
                header=_header(""),
                joint_names=["elbow_joint", "wrist_1_joint"],
                displacements=np.zeros(0),
                velocities=np.array([0.1]),
                duration=0.0,
            ),
            "control_msgs/msg/JointJog",
            "2 joint_names and 1 velocities",
        ),
        (
            arm.jog,
            Jog(
                header=_header(""),
                joint_names=["elbow_joint"],
                displacements=np.array([0.1]),
                velocities=np.array([0.1]),
                duration=0.0,
            ),
            "control_msgs/msg/JointJog",
            "displacements",
        ),
    ]
    for writer, msg, msgtype, expected in bad:
        arm.send(writer, msg, msgtype)
        line = arm.proc.wait_for(expected, 5.0)
        assert line.startswith("ros2: a message on /arm/delta_")
        assert "Traceback" not in arm.proc.output
    wait_until(
        lambda: {kv.key: kv.value for kv in arm.state.last().values}["dropped"] == str(len(bad)),
        5.0,
    )
    after = arm.client.status()
    assert after["mode"] == "hold" and after["q"] == before


def test_a_latched_mode_is_servos_invalid_status_and_an_error_level(arm):
    """An e-stop (through Zenoh) shows on ROS 2 as Servo's -1 and an ERROR-level state
    saying the mode; a twist meanwhile is dropped saying why; resume clears both."""
    _hold(arm)
    arm.client.estop()
    try:  # (the two topics are published apart: each is waited for)
        wait_until(lambda: arm.status.last().data == -1 and arm.state.last().level == 2, 5.0)
        assert arm.state.last().message.startswith("estop")
        arm.send(arm.twist, _twist("base", (0.01, 0.0, 0.0)), "geometry_msgs/msg/TwistStamped")
        arm.proc.wait_for("refused during estop", 5.0)
    finally:  # (the arm is shared: never left latched for the next test)
        arm.client.resume()
        arm.client.release()
    wait_until(lambda: arm.status.last().data == 0 and arm.state.last().level == 0, 5.0)


def test_a_tool_frame_pose_target_is_relative_to_the_tool(arm):
    """A PoseStamped in the tool's frame (frame_id 'tool'): 5 cm along the tool's own z,
    its orientation unchanged, reached where the tool's z axis pointed."""
    from qpik.model.rotations import quat2mat

    _hold(arm)
    here = arm.client.status()
    goal = np.array(here["position"]) + quat2mat(np.array(here["quat"])) @ [0.0, 0.0, 0.05]
    ts = store().types
    P, Q, Pose, PS = (
        ts[f"geometry_msgs/msg/{n}"] for n in ("Point", "Quaternion", "Pose", "PoseStamped")
    )
    msg = PS(
        header=_header("tool"),
        pose=Pose(position=P(0.0, 0.0, 0.05), orientation=Q(0.0, 0.0, 0.0, 1.0)),
    )
    last = (here["goal"] or {}).get("id")
    arm.send(arm.target, msg, "geometry_msgs/msg/PoseStamped")
    wait_until(
        lambda: (g := arm.client.status()["goal"]) and g["id"] != last and g["status"] == "reached",
        15.0,
    )
    assert np.linalg.norm(_position(arm.pose.last()) - goal) < 1e-3


@pytest.mark.parametrize(
    ("state", "code"),
    [
        ({"mode": "hold"}, 0),
        ({"mode": "estop", "safety": "halt_singularity"}, -1),
        ({"mode": "twist", "safety": "decelerate_singularity"}, 1),
        ({"mode": "twist", "safety": "halt_collision"}, 5),
        ({"mode": "twist", "safety": "ok", "qp": {"status": "limited"}}, 6),
        ({"mode": "pose", "goal": {"kind": "move", "status": "reached"}}, 7),
        ({"mode": "hold", "goal": {"kind": "move", "status": "reached"}}, 0),
    ],
)
def test_servo_status_codes(state, code):
    """The state's mode, safety status, QP status and goal as MoveIt Servo's status code."""
    from qpik.ros2.face import servo_status

    assert servo_status(state) == code
