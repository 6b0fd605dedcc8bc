"""Security defaults of every socket the project opens (docs/security.md).

- every listening/bound socket binds to 127.0.0.1 unless configured otherwise (the bound
  address is read back from the live socket);
- the mocap and radio receivers accept datagrams only from their allow-lists (default
  loopback 127.0.0.1): a datagram sent from 127.0.0.2 (Linux routes all of 127/8 on lo) is
  dropped and counted;
- the video link serves its stream (and snapshot) and nothing else;
- a source audit: every place in the package that creates a socket is listed in AUDITED, so
  a new socket fails this test until someone has checked it.
"""

from __future__ import annotations

import ast
import http.client
import socket
import struct
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from pymavlink.dialects.v20 import common as mavlink

from uav_corridor.ros.testing import node_parameters
from uav_corridor.util.paths import config_file

PACKAGE = Path(__file__).resolve().parents[2] / "uav_corridor"
OUTSIDER = "127.0.0.2"  # a sender that is not on any default allow-list


def sender_from(host: str) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((host, 0))
    return sock


# --- the audit ---------------------------------------------------------------------------------

#: (module, enclosing function) of every socket the package creates, with the default that was
#: checked (docs/security.md has the table).
AUDITED = {
    ("util/net.py", "free_udp_port"): "probe bind on the given host (default 127.0.0.1), closed",
    ("util/net.py", "free_tcp_port"): "probe bind on the given host (default 127.0.0.1), closed",
    ("util/net.py", "free_port"): "probe bind on the given host (default 127.0.0.1), closed",
    ("ros/mocap_bridge.py", "__init__"): "Vicon receiver, bind_address 127.0.0.1, allow-list",
    ("sim/radio.py", "__init__"): "DSM2/MAVLink receivers, radio.bind_address 127.0.0.1",
    ("sim/simulation.py", "_open"): "Vicon sender, connect()ed to vicon.host:vicon.port",
    ("sim/camera.py", "__init__"): "socketpair to the renderer process (no network)",
    ("camera/mjpeg.py", "_Server"): "video link HTTP server, MjpegServer host 127.0.0.1",
    ("control/link.py", "__init__"): "radio_bridge UDP link: udpout connect()ed to the peer; "
                                     "udpin bound as given, answering its first host only",
    ("tools/replay_mocap.py", "run"): "replay-mocap sender, never bound explicitly (tool)",
    ("tools/bench/estimation.py", "_send"): "benchmark sender to loopback, never bound (tool)",
    ("tools/bench/control.py", "bench_latency"): "benchmark receiver bound to 127.0.0.1",
    ("tools/bench/sim.py", "__init__"): "benchmark radio sender to loopback (tool)",
    ("tools/bench/sim.py", "run"): "benchmark Vicon sink bound to 127.0.0.1",
    ("tools/bench/station_wire.py", "_relay"): "benchmark timing relays bound to 127.0.0.1 "
                                                 "(tool)",
    ("faults/udp_proxy.py", "__init__"): "fault proxy link (test tool): both sockets bound to "
                                         "127.0.0.1, the target socket connect()ed",
    ("faults/mjpeg_relay.py", "_run"): "fault relay's client of the sim's video link (tool)",
    ("ros/foxglove_bridge.py", "__init__"): "Foxglove WebSocket server (foxglove-sdk), host "
                                            "127.0.0.1, no authentication",
}
SOCKET_CALLS = {"socket", "socketpair", "create_connection", "create_server",
                "ThreadingHTTPServer", "HTTPServer", "mavlink_connection", "start_server"}


class _Sites(ast.NodeVisitor):
    """Socket-creating calls with their innermost enclosing function (or class, for a class
    that derives from an HTTP server)."""

    def __init__(self, module: str) -> None:
        self.module, self.stack, self.found = module, ["<module>"], []

    def _scope(self, node: ast.AST) -> None:
        self.stack.append(node.name)  # type: ignore[attr-defined]
        self.generic_visit(node)
        self.stack.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = _scope  # noqa: N815 (ast visitor names)

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        bases = {getattr(b, "attr", getattr(b, "id", "")) for b in node.bases}
        if bases & SOCKET_CALLS:
            self.found.append((self.module, node.name, node.lineno))
        self._scope(node)

    def visit_Call(self, node: ast.Call) -> None:
        name = getattr(node.func, "attr", getattr(node.func, "id", ""))
        if name in SOCKET_CALLS:
            self.found.append((self.module, self.stack[-1], node.lineno))
        self.generic_visit(node)


def socket_sites() -> list[tuple[str, str, int]]:
    """(module, enclosing function, line) of every socket-creating call in the package."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        sites = _Sites(str(path.relative_to(PACKAGE)))
        sites.visit(ast.parse(path.read_text()))
        found += sites.found
    return found


def test_every_socket_in_the_package_was_audited() -> None:
    sites = {(module, function) for module, function, _ in socket_sites()}
    unaudited = sorted(sites - set(AUDITED))
    assert not unaudited, f"sockets not in the security audit (docs/security.md): {unaudited}"
    assert ("ros/mocap_bridge.py", "__init__") in sites  # the audit finds real sockets


# --- mocap_bridge ------------------------------------------------------------------------------

def test_mocap_bridge_binds_loopback_and_drops_outsiders(
        ros_context: Any, executor: Any, spin_until: Callable[..., bool], udp_port: int) -> None:
    from uav_corridor.protocols import vicon
    from uav_corridor.ros.mocap_bridge import MocapBridge

    node = MocapBridge(context=ros_context,
                       parameter_overrides=node_parameters("mocap_bridge", port=udp_port))
    executor.add_node(node)
    assert node._sock.getsockname() == ("127.0.0.1", udp_port)
    data = vicon.encode(vicon.ViconPacket(
        1, (vicon.ViconObject("uav", (1.0, 2.0, 3.0), (0.0, 0.0, 0.0)),)))
    with sender_from(OUTSIDER) as outsider, sender_from("127.0.0.1") as insider:
        outsider.sendto(data, ("127.0.0.1", udp_port))
        assert spin_until(lambda: node.stream.counters["rejected_sender"] == 1, 10.0)
        assert node.stream.counters["frames"] == 0
        insider.sendto(data, ("127.0.0.1", udp_port))
        assert spin_until(lambda: node.stream.counters["frames"] == 1, 10.0)
    assert node.diagnostics.report().values["rejected_sender"] == "1"


def test_foxglove_bridge_listens_on_loopback_only(ros_context: Any, executor: Any) -> None:
    """The server socket is foxglove-sdk's (Rust): its address is read from the process's
    listening sockets."""
    import psutil

    from uav_corridor.ros.foxglove_bridge import FoxgloveBridge

    node = FoxgloveBridge(context=ros_context, parameter_overrides=node_parameters(
        "foxglove_bridge", port=0))
    try:
        listening = {c.laddr for c in psutil.Process().net_connections(kind="tcp")
                     if c.status == psutil.CONN_LISTEN and c.laddr.port == node.port}
        assert {(a.ip, a.port) for a in listening} == {("127.0.0.1", node.port)}
    finally:
        node.destroy_node()
    block = yaml.safe_load(config_file("foxglove_bridge.yaml").read_text())
    assert block["foxglove_bridge"]["ros__parameters"]["host"] == "127.0.0.1"


def test_mocap_defaults_in_config_files() -> None:
    block = yaml.safe_load(config_file("mocap_bridge.yaml").read_text())
    params = block["mocap_bridge"]["ros__parameters"]
    assert params["bind_address"] == "127.0.0.1"
    assert params["stream"]["allowed_senders"] == ["127.0.0.1"]


# --- sim_node radio receivers ------------------------------------------------------------------

@pytest.fixture
def sim_node(ros_context: Any, executor: Any) -> Iterator[Any]:
    from uav_corridor.ros.sim_node import SimNode

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as vicon_sink:
        vicon_sink.bind(("127.0.0.1", 0))
        node = SimNode(context=ros_context, parameter_overrides=node_parameters(
            "sim_node", vicon__port=vicon_sink.getsockname()[1], radio__dsm2_port=0,
            radio__mavlink_port=0, camera__enabled=False))
        executor.add_node(node)
        yield node


def dsm2_frame() -> bytes:
    words = [(ch << 11) | 1024 for ch in range(7)]
    return bytes([0, 0x12]) + struct.pack(">7H", *words)


def test_sim_radio_receivers_bind_loopback_and_drop_outsiders(
        sim_node: Any, spin_until: Callable[..., bool]) -> None:
    sim = sim_node.sim
    dsm_addr = sim.dsm_endpoint._sock.getsockname()
    mav_addr = sim.mavlink_endpoint._sock.getsockname()
    assert dsm_addr[0] == "127.0.0.1" and mav_addr[0] == "127.0.0.1"
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    heartbeat = bytes(gcs.heartbeat_encode(6, 8, 0, 0, 4).pack(gcs))

    def counter(key: str) -> int:
        return sim_node.sim.counters()[key]

    with sender_from(OUTSIDER) as outsider, sender_from("127.0.0.1") as insider:
        outsider.sendto(dsm2_frame(), dsm_addr)
        outsider.sendto(heartbeat, mav_addr)
        assert spin_until(lambda: counter("dsm2 rejected_sender") == 1
                          and counter("mavlink rejected_sender") == 1, 10.0)
        assert counter("dsm2 frames") == 0 and counter("mavlink messages") == 0
        assert sim.mavlink.ground_station is None  # an outsider never becomes the GCS
        insider.sendto(dsm2_frame(), dsm_addr)
        insider.sendto(heartbeat, mav_addr)
        assert spin_until(lambda: counter("dsm2 frames") == 1
                          and counter("mavlink messages") == 1, 10.0)
        assert sim.mavlink.ground_station == insider.getsockname()


def test_sim_defaults_in_config_files() -> None:
    from uav_corridor.sim.config import SimConfig

    config = SimConfig()
    assert config.radio.bind_address == "127.0.0.1"
    assert tuple(config.radio.allowed_senders) == ("127.0.0.1",)
    assert config.camera.video_host == "127.0.0.1"
    assert config.vicon.host == "127.0.0.1"
    params = yaml.safe_load(config_file("sim_node.yaml").read_text())["sim_node"][
        "ros__parameters"]
    assert params["radio"]["bind_address"] == "127.0.0.1"
    assert params["radio"]["allowed_senders"] == ["127.0.0.1"]
    assert params["camera"]["video_host"] == "127.0.0.1"


def test_s1_sim_vicon_sender_is_not_bound_to_all_interfaces(
        sim_node: Any, spin_until: Callable[..., bool]) -> None:
    assert spin_until(lambda: sim_node.sim.counters()["vicon sent"] > 0
                      if "vicon sent" in sim_node.sim.counters() else
                      sim_node.sim.time_s > 0.1, 10.0)
    host, port = sim_node.sim._vicon_sock.getsockname()
    assert port != 0 and host == "127.0.0.1"


# --- radio_bridge links ------------------------------------------------------------------------

def test_radio_bridge_loopback_link_binds_loopback(udp_port: int) -> None:
    from uav_corridor.control.link import open_link

    link = open_link(f"udpout:127.0.0.1:{udp_port}")
    try:
        assert link._sock.getsockname()[0] == "127.0.0.1"
    finally:
        link.close()
    params = yaml.safe_load(config_file("radio_bridge.yaml").read_text())["radio_bridge"][
        "ros__parameters"]
    assert params["dsm2_host"] == "127.0.0.1"
    assert params["mavlink_url"].startswith("udpout:127.0.0.1:")


def test_s2_udpout_link_hears_only_its_peer(udp_port: int) -> None:
    from uav_corridor.control.link import open_link

    with sender_from("127.0.0.3") as vehicle, sender_from(OUTSIDER) as outsider:
        link = open_link(f"udpout:127.0.0.3:{vehicle.getsockname()[1]}")
        try:
            link.write(b"hello")
            local = link._sock.getsockname()
            outsider.sendto(b"spoofed", ("127.0.0.1", local[1]))
            assert link.read(0.5) != b"spoofed"
            assert local[0] != "0.0.0.0"
        finally:
            link.close()


def test_s3_udpin_link_cannot_be_hijacked(udp_port: int) -> None:
    from uav_corridor.control.link import open_link

    link = open_link(f"udpin:127.0.0.1:{udp_port}")
    with sender_from("127.0.0.1") as vehicle, sender_from(OUTSIDER) as outsider:
        try:
            vehicle.sendto(b"heartbeat", ("127.0.0.1", udp_port))
            assert link.read(2.0) == b"heartbeat"
            outsider.sendto(b"me instead", ("127.0.0.1", udp_port))
            link.read(2.0)
            link.write(b"arm")
            outsider.settimeout(0.5)
            with pytest.raises(TimeoutError):
                outsider.recvfrom(100)
        finally:
            link.close()


# --- the video link ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def video_server() -> Iterator[Any]:
    from uav_corridor.camera.mjpeg import MjpegServer

    server = MjpegServer(port=0).start()
    server.publish(np.full((24, 32, 3), 128, np.uint8))
    yield server
    server.close()


def request(server: Any, method: str, path: str) -> tuple[int, dict[str, str], bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=5.0)
    try:
        conn.putrequest(method, path, skip_host=False, skip_accept_encoding=True)
        conn.endheaders()
        response = conn.getresponse()
        body = b"" if path.startswith("/stream") and response.status == 200 else response.read()
        return response.status, dict(response.getheaders()), body
    finally:
        conn.close()


def test_video_server_binds_loopback_by_default(video_server: Any) -> None:
    assert video_server.host == "127.0.0.1"
    assert video_server._server.server_address[0] == "127.0.0.1"


def test_video_server_serves_its_stream(video_server: Any) -> None:
    status, headers, _ = request(video_server, "GET", "/stream.mjpg")
    assert status == 200 and headers["Content-Type"].startswith("multipart/x-mixed-replace")
    status, headers, body = request(video_server, "GET", "/snapshot.jpg")
    assert status == 200 and body.startswith(b"\xff\xd8")


@pytest.mark.parametrize("path", [
    "/", "/index.html", "/stream", "/stream.mjpg/", "/STREAM.MJPG", "/stream.mjpg/../etc",
    "/../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "/config/", "/.git",
    "/snapshot.jpg.bak", "/uav_corridor/", "*", "http://evil/stream.mjpgx"])
def test_video_server_has_no_other_paths(video_server: Any, path: str) -> None:
    status, _, body = request(video_server, "GET", path)
    assert status in (400, 404)
    assert b"Directory listing" not in body and b"<li>" not in body


@pytest.mark.parametrize("method", ["POST", "PUT", "DELETE", "HEAD", "OPTIONS", "TRACE"])
def test_video_server_answers_only_get(video_server: Any, method: str) -> None:
    status, _, _ = request(video_server, method, "/stream.mjpg")
    assert status in (405, 501)
