"""Physics in the loop: the simulated arm's kinematics, the velocity servos, closed loop
against open loop under disturbances, no NaN, one-line errors for bad parameters."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robotkit import make_robot, random_q
from typer.testing import CliRunner

from qpik import ConfigError, load_task
from qpik.cli import app
from qpik.run.physics import PhysicsParams, build_physics_model

TASK = "ur10_physics_qp"


@pytest.mark.parametrize("name", ["ur10", "sawyer"])
def test_physics_model_has_the_same_kinematics(name, rng):
    """Dynamics, servos and a payload added: the site pose equals the kinematic model's
    to 1e-12 at random joint vectors."""
    robot = make_robot(name)
    model = build_physics_model(robot, PhysicsParams(payload=1.0))
    assert model.nu == robot.n
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, robot.site_name)
    for _ in range(20):
        q = random_q(robot, rng)
        data.qpos[robot.qpos_idx] = q
        mujoco.mj_kinematics(model, data)
        p, _quat = robot.fk(q)
        np.testing.assert_allclose(data.site_xpos[site], p, atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), robot.rotation, atol=1e-12)


def _servo_run(params: PhysicsParams, command: np.ndarray, seconds: float):
    robot = make_robot("ur10")
    model = build_physics_model(robot, params)
    data = mujoco.MjData(model)
    data.qpos[:6] = [-0.73, -2.17, -2.21, 2.81, -1.57, -2.30]
    mujoco.mj_forward(model, data)
    M = np.zeros((6, 6))
    mujoco.mj_fullM(model, data, M)  # MuJoCo 4 signature
    bias = data.qfrc_bias.copy()
    data.ctrl[:] = command
    for _ in range(round(seconds / params.timestep)):
        mujoco.mj_step(model, data)
    return data.qvel.copy(), M, bias


def test_velocity_servo_reaches_the_command_without_gravity():
    """A constant command is reached within the servo's time constant (M / (kv + d)):
    after 10 time constants the velocity is kv / (kv + d) times the command, to 1 %."""
    params = PhysicsParams(gravity=False, kv=200.0, damping=0.5, armature=0.05)
    command = np.array([0.2, -0.1, 0.15, 0.3, -0.2, 0.25])  # [rad/s]
    _, M, _ = _servo_run(params, command, 0.001)
    tau = np.max(np.diag(M) + params.armature) / (params.kv + params.damping)
    qvel, _, _ = _servo_run(params, command, 10 * tau)
    np.testing.assert_allclose(
        qvel, params.kv / (params.kv + params.damping) * command, rtol=0.01, atol=1e-4
    )
    early, _, _ = _servo_run(params, command, 0.2 * tau)
    slowest = int(np.argmax(np.diag(M)))
    assert abs(early[slowest]) < 0.5 * abs(command[slowest])  # the heaviest joint lags


def test_gravity_drift_is_as_the_gains_predict():
    """Zero command under gravity: a velocity servo settles at q_dot = -g(q) / (kv + d)
    (a slow drift, not a sag to rest)."""
    params = PhysicsParams(gravity=True, kv=400.0, damping=0.5)
    qvel, M, bias = _servo_run(params, np.zeros(6), 0.001)
    tau = np.max(np.diag(M) + params.armature) / (params.kv + params.damping)
    qvel, _, _ = _servo_run(params, np.zeros(6), 10 * tau)
    expected = -bias / (params.kv + params.damping)
    assert np.abs(expected).max() > 0.01  # gravity matters at this pose
    np.testing.assert_allclose(qvel, expected, rtol=0.05, atol=2e-3)


def test_closed_loop_holds_the_path_where_open_loop_drifts():
    """Same servos, gravity, payload, friction, noise, latency and push: the closed-loop
    error stays bounded and returns toward zero; the open loop's grows."""
    closed = load_task(TASK).run()
    open_loop = load_task(TASK, {"law.name": "open_loop"}).run()
    assert closed.e_pos.max() < 0.03  # [m]
    k = lambda t: round(t / closed.reference.dt)  # noqa: E731
    assert closed.e_pos[k(2.6)] < closed.e_pos[k(2.1)]  # back toward the path after the push
    assert closed.e_pos[-1] < closed.e_pos.max()
    assert open_loop.e_pos[-1] > 0.2
    assert open_loop.e_pos[-1] > 10 * closed.e_pos[-1]
    s = closed.summary()
    assert s["limit_violations"]["velocity_steps"] == 0
    assert s["physics"]["max_velocity_tracking_error"] < 1.0


@pytest.mark.parametrize(
    "disturbance",
    [
        {"simulation.payload": 5.0},
        {"simulation.noise": 0.005},
        {"simulation.latency": 5},
        {"simulation.frictionloss": 10.0},
        {"simulation.pulse": {"force": [0.0, 0.0, -300.0], "start": 1.0, "duration": 0.3}},
    ],
    ids=["payload", "noise", "latency", "friction", "pulse"],
)
def test_no_nan_under_disturbances(disturbance):
    """Every disturbance the config allows: finite commands, poses and torques."""
    r = load_task(TASK, {"reference.durations": [0.5, 0.5, 0.5, 0.5], **disturbance}).run()
    assert np.isfinite(r.qd).all() and np.isfinite(r.position).all()
    assert np.isfinite(r.physics.actuator_force).all()


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"simulation.payload": -1.0}, "simulation.payload"),
        ({"simulation.timestep": 0.0}, "simulation.timestep"),
        ({"simulation.kv": -5.0}, "simulation.kv"),
        ({"simulation.latency": -1}, "simulation.latency"),
    ],
)
def test_bad_physics_parameters_are_one_line_errors(override, field):
    """Negative mass, zero timestep, negative gains or latency."""
    with pytest.raises(ConfigError, match=field) as info:
        load_task(TASK, override).run()
    assert "\n" not in str(info.value)


def test_physics_params_validate_themselves():
    """The Python API checks too."""
    with pytest.raises(ConfigError, match="simulation.damping"):
        PhysicsParams(damping=-1.0)


def test_cli_sim_physics_writes_measured_columns(tmp_path):
    """qpik run --sim physics: steps.csv gains measured velocity, torque and measured q."""
    out = tmp_path / "phys"
    runner = CliRunner()
    result = runner.invoke(
        app,
        [
            "run",
            "ur10_waypoints_1khz",
            "--sim",
            "physics",
            "--out",
            str(out),
            "--no-plots",
            "--no-rerun",
        ],
    )
    assert result.exit_code == 0, result.output
    header = (out / "steps.csv").read_text().splitlines()[0].split(",")
    for prefix in ("qv_", "tau_", "qm_"):
        assert f"{prefix}elbow_joint" in header


def test_seed_edge_in_physics_qp_slows_down_where_the_closed_form_overdrives():
    """The seed path in MuJoCo: on edge c1 -> c2 J^-1 commands far beyond the servos'
    range and leaves the path; the QP keeps every command within the velocity limits and
    stays within 150 mm, back on the path at the end."""
    qp = load_task("ur10_seed_physics_qp").run()
    closed = load_task("ur10_seed_physics_qp", {"resolver.name": "inverse"}).run()
    assert np.all(np.abs(qp.qd) <= qp.robot.v_max + 1e-12)
    assert qp.e_pos.max() < 0.15 and qp.e_pos[-1] < 0.02
    assert np.abs(closed.qd).max() > 10 * qp.robot.v_max.max()
    assert closed.e_pos.max() > 3 * qp.e_pos.max()


def test_physics_step_divides_the_control_step():
    """A requested physics step that does not divide the control step becomes the largest
    one that does and is no longer (the seed's 48.8 ms control step: 49 steps of 0.996 ms)."""
    r = load_task("ur10_seed", {"simulation.type": "physics"}).run()
    dt = r.reference.dt
    ts = r.physics.timestep
    assert ts <= 0.001 and abs(dt / ts - round(dt / ts)) < 1e-9
    assert round(dt / ts) == 49
