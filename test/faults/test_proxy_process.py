"""The fault proxy in its own process: ports, faults sent over the pipe, the shared clock."""

from __future__ import annotations

import math
import socket
import time

import pytest

from uav_corridor.faults.proxy_process import LinkSpec, ProxyProcess
from uav_corridor.faults.schedule import Fault
from uav_corridor.faults.udp_proxy import LinkConfig, ProxyError
from uav_corridor.protocols import vicon


def frame(n: int) -> bytes:
    return vicon.encode(vicon.ViconPacket(n, (vicon.ViconObject.occluded_object("uav"),)))


def receive_all(sock: socket.socket, quiet_s: float = 0.3) -> list[bytes]:
    sock.settimeout(quiet_s)
    out = []
    while True:
        try:
            out.append(sock.recv(2048))
        except TimeoutError:
            return out


def test_links_forward_follow_faults_from_the_pipe_and_share_the_wire_clock() -> None:
    mocap, radio = (socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2))
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for sock in (mocap, radio):
            sock.bind(("127.0.0.1", 0))
        specs = [LinkSpec(LinkConfig("vicon", mocap.getsockname()[1]), "vicon", True),
                 LinkSpec(LinkConfig("dsm2", radio.getsockname()[1]), "radio"),
                 LinkSpec(LinkConfig("mavlink", radio.getsockname()[1]), "radio")]
        with ProxyProcess(specs) as proxy:
            assert proxy.clock() == -math.inf
            sender.sendto(frame(150), ("127.0.0.1", proxy.port("vicon")))
            assert receive_all(mocap) == [frame(150)]
            assert proxy.clock() == pytest.approx(1.5)  # frame 150 at 100 Hz
            proxy.add("vicon", Fault("blackout", 2.0, 1.0))
            proxy.add("radio", Fault("loss", 0.0, probability=1.0))  # both radio links
            for n in (199, 250, 301):  # 1.99 s passes, 2.50 s is blacked out, 3.01 s passes
                sender.sendto(frame(n), ("127.0.0.1", proxy.port("vicon")))
                time.sleep(0.01)
            sender.sendto(b"dsm", ("127.0.0.1", proxy.port("dsm2")))
            sender.sendto(b"mav", ("127.0.0.1", proxy.port("mavlink")))
            assert receive_all(mocap) == [frame(199), frame(301)]
            assert receive_all(radio) == []
            live = proxy.counters()
            assert live["vicon"]["forward blackout"] == 1
        final = proxy.final_counters
        assert final["dsm2"]["forward lost"] == final["mavlink"]["forward lost"] == 1
        assert final["vicon"]["forward forwarded"] == 3
    finally:
        for sock in (mocap, radio, sender):
            sock.close()


def test_unknown_schedules_and_duplicate_names_are_refused() -> None:
    spec = LinkSpec(LinkConfig("vicon", 9), "vicon")
    with pytest.raises(ValueError, match="unique"):
        ProxyProcess([spec, spec])
    proxy = ProxyProcess([spec])
    with pytest.raises(KeyError, match="no proxy link follows schedule 'camera'"):
        proxy.add("camera", Fault("black", 0.0))


def test_a_port_that_cannot_be_bound_is_reported_by_the_parent() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        proxy = ProxyProcess([LinkSpec(LinkConfig("vicon", 9, listen_port=port), "vicon")])
        with pytest.raises(ProxyError, match="cannot bind"):
            proxy.start()
