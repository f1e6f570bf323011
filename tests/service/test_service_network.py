"""The service among other participants: a remote robot process, a client that dies, a
password, a router between several services and clients (all on loopback)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from servicekit import descendants, endpoint, free_port, running, serve, wait_until

from qpik.client import Client, ServiceUnavailable


def test_remote_robot_tracks_a_goal_and_a_silent_robot_holds(launch, clients):
    """`qpik robot-sim` in its own process is the service's robot: a pose goal is reached
    through it; killing it makes the service report robot_stale and command nothing, until
    an explicit resume with the robot back."""
    robot_port = free_port()
    sim = launch("robot-sim", "--listen", endpoint(robot_port), ready="robot-sim")
    _, port = serve(launch, "--plant", "remote", "--connect", endpoint(robot_port))
    arm = clients(port)
    goal = [0.6, -0.1, 1.15]
    reply = arm.move_to(goal, duration=1.0, wait=True)
    assert reply["outcome"]["status"] == "reached"
    assert np.linalg.norm(np.subtract(arm.status()["position"], goal)) < 1e-3
    sim.kill()
    state = wait_until(lambda: (s := arm.status())["mode"] == "robot_stale" and s, 3.0)
    assert not np.any(state["qd"]) and "no robot state" in state["reason"]
    with pytest.raises(Exception, match="refused during robot_stale"):
        arm.move_to(goal)


def test_a_killed_service_leaves_no_loop_or_bridge_running(launch):
    """SIGKILL to the service process alone (no handler of its own runs): its loop
    process sees it gone and exits, and the loop's bridge to the remote robot follows;
    the robot, without commands, stops on its own watchdog. Nothing is left running."""
    import signal

    robot_port = free_port()
    sim = launch("robot-sim", "--listen", endpoint(robot_port), ready="robot-sim")
    proc, _ = serve(launch, "--plant", "remote", "--connect", endpoint(robot_port))
    below = descendants(proc.popen.pid)
    assert any("-m qpik.service.loop" in c for c in below.values())
    assert any("qpik.service.robot.bridge" in c for c in below.values())
    os.kill(proc.popen.pid, signal.SIGKILL)
    wait_until(lambda: not any(running(pid) for pid in below), 10.0)
    assert sim.popen.poll() is None  # the robot runs on, holding still
    sim.signal(signal.SIGTERM)
    assert sim.wait(timeout=10) == 0
    report = json.loads(sim.output.split("robot-sim stopped: ", 1)[1].replace("\n", ""))
    assert report["watchdog_trips"] >= 1  # the commands stopped: its watchdog zeroed them


def test_a_client_killed_mid_stream_halts_the_arm(launch, clients, tmp_path):
    """A client process streaming twists is killed (SIGKILL, no goodbye): the twist
    timeout brings the arm to rest."""
    _, port = serve(launch, "--plant", "kinematic")
    script = tmp_path / "streamer.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import time
            from qpik.client import Client
            c = Client("arm", ["{endpoint(port)}"])
            print("streaming", flush=True)
            for _ in range(100_000):
                c.servo(linear=[0.0, 0.0, 0.05])
                time.sleep(0.01)
            """
        )
    )
    streamer = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert "streaming" in streamer.stdout.readline()
        arm = clients(port)
        wait_until(lambda: arm.status()["mode"] == "twist", 10.0)
        streamer.kill()
        streamer.wait(timeout=10)
        killed = arm.status()["t"]  # [s] the loop's clock, after the kill
        state = wait_until(
            lambda: (s := arm.status())["mode"] == "hold" and not np.any(s["qd"]) and s, 10.0
        )
        # The twist timeout (0.1 s) and the deceleration, on the loop's own clock.
        assert state["t"] - killed < 1.0
        assert "silent" in state["reason"]
    finally:
        if streamer.poll() is None:
            streamer.kill()


def test_a_wrong_password_cannot_command(launch, clients):
    """A service started with a user and password answers the client that has them and
    nobody else."""
    _, port = serve(launch, "--plant", "kinematic", "--user", "op", "--password", "s3cret")
    with pytest.raises(ServiceUnavailable):
        clients(port, user="op", password="guess", timeout=1.0).hold()
    with pytest.raises(ServiceUnavailable):
        clients(port, timeout=1.0).hold()
    assert clients(port, user="op", password="s3cret").hold()["ok"]


def test_two_services_and_two_clients_through_a_router(launch):
    """Three kinds of process through one router: two services (each connected only to
    the router) and two clients (likewise) command their own service; both are listed."""
    router_port = free_port()
    launch("router", "--listen", endpoint(router_port))
    via = ["--connect", endpoint(router_port)]
    for name in ("left", "right"):
        serve(launch, "--plant", "kinematic", "--name", name, *via)
    made = []
    try:
        for name, goal in (("left", [0.55, -0.2, 1.1]), ("right", [0.5, -0.15, 1.1])):
            # A request bound of 10 s, not the default 2: the route to a service through
            # the router can take seconds to form on a loaded machine (a CI run missed it).
            c = Client(name, [endpoint(router_port)], timeout=10.0)
            made.append(c)
            c.move_to(goal, duration=0.5, wait=True)
            assert np.linalg.norm(np.subtract(c.status()["position"], goal)) < 1e-3
        assert made[0].list_services() == ["left", "right"]
    finally:
        for c in made:
            c.close()


def test_a_request_sent_before_the_service_is_routed_waits_for_it(launch):
    """A client linked to a router asks for a service that is not up yet: its request
    waits for the route (within its timeout) and is answered once the service comes up,
    where a query sent with no route would end at once, unanswered and unseen."""
    import threading

    router_port = free_port()
    launch("router", "--listen", endpoint(router_port))
    c = Client("late", [endpoint(router_port)], timeout=60.0)
    try:
        c._await_link()  # linked to the router: only the service is missing
        answer: dict = {}
        asking = threading.Thread(target=lambda: answer.update(c.request("status")))
        asking.start()
        serve(launch, "--plant", "kinematic", "--name", "late", "--connect", endpoint(router_port))
        asking.join(timeout=70.0)
        assert not asking.is_alive() and answer["ok"]
        assert len(answer["state"]["q"]) == 6  # the service's UR10 answered
    finally:
        c.close()


def test_live_rerun_web_viewer_is_served(launch, clients):
    """`--rerun serve` streams the states to a Rerun web viewer on the given port: the
    viewer answers over HTTP while the service runs, and the service still serves."""
    import urllib.request

    web, grpc = free_port(), free_port()
    _, port = serve(
        launch,
        "--plant",
        "kinematic",
        "--rerun",
        "serve",
        "--rerun-web-port",
        str(web),
        "--rerun-grpc-port",
        str(grpc),
    )
    with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as page:
        assert page.status == 200 and b"html" in page.read(2000).lower()
    assert clients(port).move_to([0.55, -0.2, 1.1], duration=0.5, wait=True)["ok"]


def test_bad_rerun_mode_is_one_line(launch):
    """An unknown --rerun mode is refused before anything starts, naming the field."""
    proc = launch("serve", "--rerun", "hologram", "--listen", endpoint(free_port()), ready=None)
    assert proc.wait(timeout=60) == 2
    assert "service.rerun" in proc.output and "Traceback" not in proc.output


def _certificates(folder):
    """A certificate authority and a server certificate it signs for 127.0.0.1 and
    localhost (PEM files in ``folder``): (ca, cert, key) paths."""
    import datetime
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    now = datetime.datetime.now(datetime.UTC)
    valid = (now - datetime.timedelta(days=1), now + datetime.timedelta(days=1))

    def name(cn):
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder()
        .subject_name(name("qpik test CA"))
        .issuer_name(name("qpik test CA"))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(valid[0])
        .not_valid_after(valid[1])
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    cert = (
        x509.CertificateBuilder()
        .subject_name(name("localhost"))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(valid[0])
        .not_valid_after(valid[1])
        .add_extension(
            x509.SubjectAlternativeName(
                [x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]
            ),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    paths = folder / "ca.pem", folder / "cert.pem", folder / "key.pem"
    paths[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    paths[1].write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    paths[2].write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return paths


def test_tls_only_a_client_that_trusts_the_certificate_connects(launch, tmp_path):
    """A service listening on a TLS endpoint (its certificate in a Zenoh config file given
    with --zenoh-config): a client whose config trusts the CA commands it; one without the
    CA, or speaking plain TCP to the port, gets no answer."""
    import json

    ca, cert, key = _certificates(tmp_path)
    server_conf = tmp_path / "service.json5"
    server_conf.write_text(
        json.dumps(
            {
                "transport": {
                    "link": {
                        "tls": {
                            "root_ca_certificate": str(ca),
                            "listen_certificate": str(cert),
                            "listen_private_key": str(key),
                        }
                    }
                }
            }
        )
    )
    client_conf = tmp_path / "client.json5"
    client_conf.write_text(
        json.dumps({"transport": {"link": {"tls": {"root_ca_certificate": str(ca)}}}})
    )
    port = free_port()
    tls = f"tls/127.0.0.1:{port}"
    launch("serve", "--plant", "kinematic", "--listen", tls, "--zenoh-config", str(server_conf))
    made = []
    try:
        c = Client("arm", [tls], config_file=str(client_conf), timeout=2.0)
        made.append(c)
        assert c.hold()["ok"]
        assert c.status()["mode"] == "hold"
        # The same wait, and the service known to be up: refused for the link alone.
        c = Client("arm", [tls], timeout=2.0)
        made.append(c)
        with pytest.raises(ServiceUnavailable):
            c.hold()  # no CA: the TLS handshake fails
        c = Client("arm", [endpoint(port)], timeout=2.0)
        made.append(c)
        with pytest.raises(ServiceUnavailable):
            c.hold()  # plain TCP to the TLS port
    finally:
        for c in made:
            c.close()
    # The CLI client reads the same file from $QPIK_ZENOH_CONFIG.
    env = dict(os.environ, QPIK_ZENOH_CONFIG=str(client_conf))
    out = subprocess.run(
        [sys.executable, "-m", "qpik", "client", "status", "--connect", tls, "--json"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["mode"] == "hold"


def test_a_bad_zenoh_config_file_is_one_line(launch, tmp_path):
    """A Zenoh config file that does not parse stops qpik serve before anything starts:
    one line naming the file, the line and column and what was expected; exit 2."""
    bad = tmp_path / "bad.json5"
    bad.write_text("{ transport: { link: { tls: { root_ca_certificate: 5 } } } }")
    proc = launch(
        "serve", "--zenoh-config", str(bad), "--listen", endpoint(free_port()), ready=None
    )
    assert proc.wait(timeout=60) == 2
    assert f"zenoh config {bad}: line 1:" in proc.output and "expected a string" in proc.output
    assert "Traceback" not in proc.output and "leaked" not in proc.output


def test_a_connect_where_nothing_answers_times_out_in_one_line():
    """A client and a service pointed at an endpoint that accepts and never answers (a
    listener in a network namespace of the test's own): the client's first request raises
    ServiceUnavailable saying it timed out; ``qpik serve --connect`` exits 2 with one line
    saying so; neither hangs (the namespace's command is killed at its bound)."""
    from netkit import in_own_network

    probe = (
        "from qpik.client import Client, ServiceUnavailable\n"
        "try:\n"
        "    Client('arm', ['tcp/127.0.0.1:7999'], timeout=1.0).status()\n"
        "except ServiceUnavailable as exc:\n"
        "    print(exc)\n"
    )
    done = in_own_network([sys.executable, "-c", probe], (7999,), timeout=60)
    assert "connect: timed out after 1 s: nothing answered at tcp/127.0.0.1:7999" in done.stdout
    done = in_own_network(
        [
            sys.executable,
            "-m",
            "qpik",
            "serve",
            "--plant",
            "kinematic",
            "--listen",
            "tcp/127.0.0.1:7998",
            "--connect",
            "tcp/127.0.0.1:7999",
        ],
        (7999,),
        timeout=120,
    )
    assert done.returncode == 2, done.stdout + done.stderr
    assert "service.connect: timed out after 5 s: nothing answered" in done.stderr
    assert "Traceback" not in done.stderr
