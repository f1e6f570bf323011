"""``qpik serve`` (the controller service), ``qpik client ...`` (a client of it) and
``qpik robot-sim`` (a simulated remote robot)."""

from __future__ import annotations

import json
import signal
import threading
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from qpik.cli.app import RobotAddress, RobotRealtime, app, console, err_console, fail
from qpik.errors import QpikError

__all__ = ["client_app", "robot_sim", "serve"]

client_app = typer.Typer(
    help="Talk to a running service (qpik serve): requests, the state stream, the list.",
    no_args_is_help=True,
    rich_markup_mode=None,  # help texts carry units in brackets ([s], [m/s]): not markup
)
app.add_typer(client_app, name="client")

Listen = Annotated[  # qpik serve's
    list[str] | None,
    typer.Option(
        "--listen", help="Zenoh endpoint to listen on (repeat; default tcp/127.0.0.1:7447)."
    ),
]
Connect = Annotated[
    list[str] | None, typer.Option("--connect", help="Zenoh endpoint to connect to (repeat).")
]
ConnectTo = Annotated[  # the clients' and robot-sim's: they connect to a service by default
    list[str] | None,
    typer.Option(
        "--connect", help="Zenoh endpoint to connect to (repeat; default tcp/127.0.0.1:7447)."
    ),
]


def _serve_overrides(
    name, rate, listen, connect, record, plant, user, password, robot_address=None,
    robot_realtime=None,
) -> dict[str, Any]:  # fmt: skip
    o: dict[str, Any] = {}
    if name is not None:
        o["service.name"] = name
    if rate is not None:
        o["service.rate"] = rate
    if listen:
        o["service.listen"] = list(listen)
    if connect:
        o["service.connect"] = list(connect)
    if record is not None:
        o["service.record"] = record
    if plant is not None:
        if plant in ("remote", "franka"):
            o["robot.interface"] = plant
        else:
            o["simulation.type"] = plant
    if robot_address is not None:
        o["robot.address"] = robot_address
    if robot_realtime is not None:
        o["robot.realtime"] = robot_realtime
    if (user is None) != (password is None):
        fail("--user and --password go together")
    if user is not None:
        o["service.auth"] = {"user": user, "password": password}
    return o


def _on_signals(handler) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, handler)


@app.command()
def serve(
    service: Annotated[
        str | None,
        typer.Argument(help="Service or task YAML file, or a shipped name (default: ur10)."),
    ] = None,
    name: Annotated[
        str | None, typer.Option(help="The service's name (key prefix qpik/NAME).")
    ] = None,
    rate: Annotated[float | None, typer.Option(help="Control rate [Hz].")] = None,
    telemetry_hz: Annotated[
        float | None, typer.Option(help="[Hz] state stream rate (default 100).")
    ] = None,
    listen: Listen = None,
    connect: Connect = None,
    record: Annotated[
        str | None,
        typer.Option(
            "--record", help="Record into this folder (steps.csv, summary.json, run.rrd)."
        ),
    ] = None,
    plant: Annotated[
        str | None,
        typer.Option(
            help="kinematic, physics, remote (a robot over Zenoh) or franka (a Franka arm "
            "through libfranka at --robot-address, paced by its 1 kHz clock)."
        ),
    ] = None,
    robot_address: RobotAddress = None,
    robot_realtime: RobotRealtime = None,
    user: Annotated[
        str | None, typer.Option(help="Require this Zenoh user (with --password).")
    ] = None,
    password: Annotated[str | None, typer.Option(help="Require this Zenoh password.")] = None,
    spin: Annotated[
        bool, typer.Option("--spin", help="Busy-wait each period (a core of its own).")
    ] = False,
    cpu: Annotated[
        int | None, typer.Option(help="Pin the loop process to this CPU (Linux).")
    ] = None,
    low_latency: Annotated[
        bool,
        typer.Option(
            "--low-latency",
            help="Hold /dev/cpu_dma_latency at 0: idle CPUs poll, wake-ups are faster (Linux, "
            "root).",
        ),
    ] = False,
    rerun: Annotated[
        str | None,
        typer.Option(
            help="Live Rerun stream: spawn, serve (a web viewer), off, or a viewer's address "
            "rerun+http://HOST:PORT/proxy."
        ),
    ] = None,
    rerun_web_port: Annotated[
        int | None, typer.Option(help="--rerun serve: the web viewer's port (default 9090).")
    ] = None,
    rerun_grpc_port: Annotated[
        int | None, typer.Option(help="--rerun serve: the stream's gRPC port (default 9876).")
    ] = None,
    zenoh_config: Annotated[
        str | None,
        typer.Option(
            help="A Zenoh JSON5 config file (TLS certificates, QUIC, ...); default: "
            "$QPIK_ZENOH_CONFIG."
        ),
    ] = None,
) -> None:
    """Run the controller online until SIGINT/SIGTERM: robots and clients connect over
    Zenoh. On a signal the arm decelerates to rest, the final state is published, the
    recording written; exit code 0."""
    if plant is not None and plant not in ("kinematic", "physics", "remote", "franka"):
        fail(f"--plant: kinematic, physics, remote or franka, got {plant!r}")
    from qpik.service.server.prestart import LoopStart

    early = LoopStart()  # its imports overlap this process's (killed if nothing starts)
    try:
        svc = _start_service(
            early, service, name, rate, listen, connect, record, plant, user, password,
            telemetry_hz, spin, cpu, low_latency, zenoh_config, rerun, rerun_web_port,
            rerun_grpc_port, robot_address, robot_realtime,
        )  # fmt: skip
    finally:
        early.cancel()  # a no-op once the service took it
    spec = svc.spec
    stop = threading.Event()
    _on_signals(lambda *_: stop.set())
    console.print(svc.where(), highlight=False, soft_wrap=True)
    while not stop.is_set() and svc.running:
        stop.wait(0.2)
    at_rest = svc.shutdown()
    if svc.failed:
        err_console.print(f"[bold red]error:[/] {svc.failed}", highlight=False, soft_wrap=True)
        raise typer.Exit(code=1)
    where = f", recording in {spec.service.record}" if spec.service.record else ""
    console.print(
        f"qpik service {spec.service.name!r} stopped "
        f"({'at rest' if at_rest else 'NOT at rest'}){where}",
        highlight=False,
    )
    if svc.recording_error:  # the arm is at rest, but the recording is cut short
        err_console.print(
            f"[bold red]error:[/] {svc.recording_error} (the recording stopped there)",
            highlight=False,
            soft_wrap=True,
        )
        raise typer.Exit(code=1)


def _start_service(
    early, service, name, rate, listen, connect, record, plant, user, password,
    telemetry_hz, spin, cpu, low_latency, zenoh_config, rerun, rerun_web_port,
    rerun_grpc_port, robot_address=None, robot_realtime=None,
):  # fmt: skip
    """The service of ``qpik serve``'s flags, started with the loop process ``early``;
    a bad flag or file is one error line (exit 2)."""
    from qpik.service.server.service import Service
    from qpik.service.spec import load_service

    try:
        overrides = _serve_overrides(
            name, rate, listen, connect, record, plant, user, password, robot_address,
            robot_realtime,
        )  # fmt: skip
        if telemetry_hz is not None:
            overrides["service.telemetry_hz"] = telemetry_hz
        if spin:
            overrides["service.spin"] = True
        if cpu is not None:
            overrides["service.cpu"] = cpu
        if low_latency:
            overrides["service.low_latency"] = True
        if zenoh_config is not None:  # relative to here, not to the service file
            overrides["service.zenoh_config"] = str(Path(zenoh_config).expanduser().resolve())
        if rerun is not None:
            overrides["service.rerun"] = rerun
        if rerun_web_port is not None:
            overrides["service.rerun_web_port"] = rerun_web_port
        if rerun_grpc_port is not None:
            overrides["service.rerun_grpc_port"] = rerun_grpc_port
        spec = load_service(service, overrides)
        svc = Service(spec, early)
        svc.start()
    except QpikError as exc:
        fail(str(exc))
    return svc


# -- the client ---------------------------------------------------------------------------

Service_ = Annotated[str, typer.Option("--service", "-s", help="The service's name.")]
Json = Annotated[bool, typer.Option("--json", help="Print the reply as JSON.")]
User = Annotated[str | None, typer.Option(help="Zenoh user, for a service that needs one.")]
Password = Annotated[str | None, typer.Option(help="Zenoh password.")]
Timeout = Annotated[float, typer.Option(help="[s] how long to wait for a reply.")]


def _client(service, connect, user, password, timeout):
    from qpik.service.wire.client import Client

    try:
        return Client(service, connect or ["tcp/127.0.0.1:7447"], user, password, timeout)
    except QpikError as exc:
        fail(str(exc))


def _call(service, connect, user, password, timeout, as_json, fn) -> None:
    client = _client(service, connect, user, password, timeout)
    try:
        reply = fn(client)
    except QpikError as exc:
        fail(str(exc))
        return
    finally:
        client.close()
    if as_json:
        print(json.dumps(reply))
    else:
        _print_reply(reply)


def _print_reply(reply: Any) -> None:
    if isinstance(reply, dict) and "state" in reply:
        reply = reply["state"]
    if isinstance(reply, dict):
        for k, v in reply.items():
            if k in ("events",):
                continue
            console.print(f"{k}: {v}", highlight=False, soft_wrap=True)
    else:
        console.print(reply, highlight=False)


def _floats(text: str, n: int | None, flag: str) -> list[float]:
    try:
        values = [float(x) for x in text.replace(",", " ").split()]
    except ValueError:
        fail(f"{flag}: numbers separated by spaces or commas, got {text!r}")
    if n is not None and len(values) != n:
        fail(f"{flag}: needs {n} numbers, got {len(values)}")
    return values


@client_app.command("status")
def client_status(
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
) -> None:  # fmt: skip
    """The service's latest state."""
    _call(service, connect, user, password, timeout, json_, lambda c: c.status())


@client_app.command("list")
def client_list(
    connect: ConnectTo = None, user: User = None, password: Password = None,
    timeout: Timeout = 1.0, json_: Json = False,
) -> None:  # fmt: skip
    """The running services reachable from here."""
    # The client's own service name plays no part in the list (any valid one does).
    _call("arm", connect, user, password, timeout, json_, lambda c: c.list_services(timeout))


@client_app.command("move")
def client_move(
    position: Annotated[str, typer.Argument(help="[m] 'x y z' in the world frame.")],
    quat: Annotated[str | None, typer.Option(help="'w x y z' orientation.")] = None,
    euler_zyx: Annotated[str | None, typer.Option(help="[rad] 'z y x' ZYX Euler angles.")] = None,
    duration: Annotated[float | None, typer.Option(help="[s] time of the motion.")] = None,
    speed: Annotated[float | None, typer.Option(help="[m/s] tool speed (no duration).")] = None,
    wait: Annotated[bool, typer.Option(help="Wait until the goal is reached.")] = False,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
) -> None:  # fmt: skip
    """Move the tool to a pose."""
    p = _floats(position, 3, "POSITION")
    qv = None if quat is None else _floats(quat, 4, "--quat")
    ev = None if euler_zyx is None else _floats(euler_zyx, 3, "--euler-zyx")
    _call(
        service, connect, user, password, timeout, json_,
        lambda c: c.move_to(p, qv, ev, duration, speed, wait=wait),
    )  # fmt: skip


@client_app.command("servo")
def client_servo(
    linear: Annotated[str, typer.Option(help="[m/s] 'vx vy vz'.")] = "0 0 0",
    angular: Annotated[str, typer.Option(help="[rad/s] 'wx wy wz'.")] = "0 0 0",
    frame: Annotated[str, typer.Option(help="base or tool.")] = "base",
    seconds: Annotated[float, typer.Option(help="[s] how long to stream it.")] = 1.0,
    hz: Annotated[float, typer.Option(help="[Hz] stream rate.")] = 100.0,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
) -> None:  # fmt: skip
    """Stream a twist for a while (then the service's timeout stops the arm)."""
    lv, av = _floats(linear, 3, "--linear"), _floats(angular, 3, "--angular")
    if not 0 < seconds <= 3600 or not 0 < hz <= 10_000:
        fail("--seconds: in (0, 3600]; --hz: in (0, 10000]")

    def stream(c):
        n = max(1, round(seconds * hz))
        t0 = time.monotonic()
        for i in range(n):
            c.servo(lv, av, frame)
            time.sleep(max(0.0, t0 + (i + 1) / hz - time.monotonic()))
        return {"ok": True, "sent": n}

    _call(service, connect, user, password, timeout, json_, stream)


@client_app.command("task")
def client_task(
    task: Annotated[str, typer.Argument(help="A task YAML file (sent as its content) or a shipped task's name.")],
    wait: Annotated[bool, typer.Option(help="Wait until the path is done.")] = False,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 10.0, json_: Json = False,
) -> None:  # fmt: skip
    """Follow a task's reference path."""
    from pathlib import Path

    from qpik.config import read_task_dict

    source: Any = task
    if Path(task).is_file():
        try:
            source = read_task_dict(task)
        except QpikError as exc:
            fail(str(exc))
    _call(service, connect, user, password, timeout, json_, lambda c: c.run_task(source, wait=wait))


@client_app.command("joints")
def client_joints(
    q: Annotated[str, typer.Argument(help="[rad] the joint goal, 'q1 q2 ...'.")],
    duration: Annotated[float | None, typer.Option(help="[s] time of the motion.")] = None,
    wait: Annotated[bool, typer.Option(help="Wait until it is reached.")] = False,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
) -> None:  # fmt: skip
    """The joint trajectory controller to a configuration."""
    values = _floats(q, None, "Q")
    _call(
        service, connect, user, password, timeout, json_,
        lambda c: c.move_joints(values, duration, wait=wait),
    )  # fmt: skip


@client_app.command("switch")
def client_switch(
    start: Annotated[list[str] | None, typer.Option("--start", help="Controller to start.")] = None,
    stop: Annotated[list[str] | None, typer.Option("--stop", help="Controller to stop.")] = None,
    best_effort: Annotated[bool, typer.Option(help="Skip unknown names.")] = False,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
) -> None:  # fmt: skip
    """Start and stop controllers (ik, joint_trajectory)."""
    strictness = "best_effort" if best_effort else "strict"
    _call(
        service, connect, user, password, timeout, json_,
        lambda c: c.switch(start or [], stop or [], strictness),
    )  # fmt: skip


@client_app.command("configure")
def client_configure(
    law: Annotated[str | None, typer.Option(help="Law name.")] = None,
    gain: Annotated[float | None, typer.Option(help="[1/s] law gain.")] = None,
    resolver: Annotated[str | None, typer.Option(help="Resolver name.")] = None,
    solver: Annotated[str | None, typer.Option(help="QP solver.")] = None,
    damping: Annotated[float | None, typer.Option(help="Damping lambda.")] = None,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 5.0, json_: Json = False,
) -> None:  # fmt: skip
    """Change the law, resolver, solver, gain or damping at run time (bumpless)."""
    law_d = {k: v for k, v in (("name", law), ("gain", gain)) if v is not None}
    res_d = {
        k: v
        for k, v in (("name", resolver), ("solver", solver), ("damping", damping))
        if v is not None
    }
    if not law_d and not res_d:
        fail("configure: give at least one of --law, --gain, --resolver, --solver, --damping")
    _call(service, connect, user, password, timeout, json_, lambda c: c.configure(law_d, res_d))


@client_app.command("gripper")
def client_gripper(
    action: Annotated[str, typer.Argument(help="move, grasp or homing.")],
    width: Annotated[float | None, typer.Option(help="[m] move, grasp: the opening.")] = None,
    speed: Annotated[float, typer.Option(help="[m/s] the fingers' speed.")] = 0.05,
    force: Annotated[float, typer.Option(help="[N] grasp: the holding force.")] = 20.0,
    epsilon_inner: Annotated[
        float, typer.Option(help="[m] grasp: how much narrower the object may be.")
    ] = 0.005,
    epsilon_outer: Annotated[
        float, typer.Option(help="[m] grasp: how much wider the object may be.")
    ] = 0.005,
    wait: Annotated[bool, typer.Option(help="Wait until it ends; print its result.")] = False,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, timeout: Timeout = 20.0, json_: Json = False,
) -> None:  # fmt: skip
    """The Franka Hand (a service with --plant franka): move, grasp or homing."""
    _call(
        service, connect, user, password, timeout, json_,
        lambda c: c.gripper(action, width, speed, force, epsilon_inner, epsilon_outer,
                            wait=wait, timeout=timeout),
    )  # fmt: skip


def _simple(kind: str, doc: str):
    def command(
        service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
        password: Password = None, timeout: Timeout = 2.0, json_: Json = False,
    ) -> None:  # fmt: skip
        _call(service, connect, user, password, timeout, json_, lambda c: c.request(kind))

    command.__doc__ = doc
    client_app.command(kind)(command)


_simple("hold", "Hold the joints where they are.")
_simple("stop", "Decelerate to rest within the limits, then hold.")
_simple("estop", "Zero command now (then only resume is accepted).")
_simple(
    "resume",
    "Leave e-stop, robot_stale, robot_error (recovering the robot first) or overrun: hold "
    "where the arm is.",
)


@client_app.command("watch")
def client_watch(
    count: Annotated[int | None, typer.Option(help="Stop after this many states.")] = None,
    seconds: Annotated[float, typer.Option(help="[s] stop when none arrives for this long.")] = 5.0,
    service: Service_ = "arm", connect: ConnectTo = None, user: User = None,
    password: Password = None, json_: Json = False,
) -> None:  # fmt: skip
    """Print the state stream (one line per state); exit 1 if no state came."""
    from qpik.service.wire.transport import check_seconds

    try:
        seconds = check_seconds("--seconds", seconds)
    except QpikError as exc:
        fail(str(exc))
    if count is not None and count < 1:
        fail(f"--count: at least 1, got {count}")
    client = _client(service, connect, user, password, 2.0)
    seen = 0
    try:
        for state in client.states(timeout=seconds, count=count):
            seen += 1
            if json_:
                print(json.dumps(state), flush=True)
            else:
                p = state["position"]
                e = state.get("e_pos")
                console.print(
                    f"t {state['t']:8.3f}  {state['mode']:<11} p [{p[0]:.4f} {p[1]:.4f} {p[2]:.4f}]"
                    f"  e_pos {'-' if e is None else f'{e * 1e3:.3f} mm'}",
                    highlight=False,
                )
    except KeyboardInterrupt:
        pass
    finally:
        client.close()
    if not seen:
        err_console.print(
            f"[bold red]error:[/] no state from service {service!r} within {seconds:g} s (is "
            "qpik serve running, and --connect pointing at it?)",
            highlight=False, soft_wrap=True,
        )  # fmt: skip
        raise typer.Exit(code=1)


@app.command("robot-sim")
def robot_sim(
    service: Annotated[
        str | None,
        typer.Argument(
            help="Service file whose robot, start and simulation to simulate (default: ur10)."
        ),
    ] = None,
    name: Annotated[str | None, typer.Option(help="The service it is the robot of.")] = None,
    rate: Annotated[float | None, typer.Option(help="[Hz] the robot's state rate.")] = None,
    listen: Annotated[
        list[str] | None,
        typer.Option("--listen", help="Zenoh endpoint to listen on (repeat; default: none)."),
    ] = None,
    connect: ConnectTo = None,
    watchdog: Annotated[
        float, typer.Option(help="[s] no command for this long: zero velocity.")
    ] = 0.05,
    user: User = None,
    password: Password = None,
) -> None:
    """A simulated robot (MuJoCo) on the network, for a service with --plant remote:
    publishes its joint state, applies the service's velocity commands, until a signal."""
    from qpik.service.robot.sim import RobotSim
    from qpik.service.spec import load_service

    overrides: dict[str, Any] = {"simulation.type": "physics"}
    if name is not None:
        overrides["service.name"] = name
    if rate is not None:
        overrides["service.rate"] = rate
    if not 0 < watchdog <= 10:
        fail("--watchdog: in (0, 10] s")
    try:
        spec = load_service(service, overrides)
        sim = RobotSim(spec, watchdog)
        sim.start(list(listen or []), list(connect or ["tcp/127.0.0.1:7447"]), user, password)
    except QpikError as exc:
        fail(str(exc))
        return
    stop = threading.Event()
    _on_signals(lambda *_: stop.set())
    console.print(
        f"qpik robot-sim: the robot of service {spec.service.name!r} at {1 / spec.dt:g} Hz",
        highlight=False,
    )
    while not stop.is_set():
        stop.wait(0.2)
    report = sim.close()
    console.print(f"qpik robot-sim stopped: {json.dumps(report)}", highlight=False)


@app.command()
def router(
    listen: Annotated[
        list[str] | None,
        typer.Option(
            "--listen", help="Zenoh endpoint to listen on (repeat; default tcp/127.0.0.1:7446)."
        ),
    ] = None,
    connect: Connect = None,
    user: User = None,
    password: Password = None,
) -> None:
    """A Zenoh router (for services, robots and clients on several machines): listens on
    --listen (default tcp/127.0.0.1:7446) until a signal."""
    from qpik.service.wire.transport import open_session

    if (user is None) != (password is None):
        fail("--user and --password go together")
    endpoints = list(listen or ["tcp/127.0.0.1:7446"])
    try:
        session = open_session(
            endpoints, list(connect or []), None, user, password, require_auth=user is not None,
            mode="router",
        )  # fmt: skip
    except QpikError as exc:
        fail(str(exc))
        return
    stop = threading.Event()
    _on_signals(lambda *_: stop.set())
    console.print(f"qpik router listening on {', '.join(endpoints)}", highlight=False)
    while not stop.is_set():
        stop.wait(0.2)
    session.close()
