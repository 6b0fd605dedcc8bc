"""The UDP fault proxy on real loopback sockets: forwarding, replies, each fault, counters."""

from __future__ import annotations

import random
import socket
import time
from collections.abc import Iterator

import pytest

from uav_corridor.faults.schedule import Fault, FaultSchedule, SimClock
from uav_corridor.faults.udp_proxy import (
    FaultProxy,
    LinkConfig,
    ProxyError,
    UdpFaultLink,
    flip_bytes,
    vicon_frame_tap,
)
from uav_corridor.protocols import vicon


class Peer:
    """A UDP socket on 127.0.0.1 with a receive timeout."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(2.0)

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def received(self, count: int, quiet_s: float = 0.3) -> list[bytes]:
        """Up to `count` datagrams; stops after `quiet_s` of silence."""
        out = []
        self.sock.settimeout(quiet_s)
        while len(out) < count:
            try:
                out.append(self.sock.recv(65535))
            except TimeoutError:
                break
        return out


@pytest.fixture
def target() -> Iterator[Peer]:
    peer = Peer()
    yield peer
    peer.sock.close()


@pytest.fixture
def client() -> Iterator[Peer]:
    peer = Peer()
    yield peer
    peer.sock.close()


def start_link(target: Peer, *faults: Fault, clock: object = None, seed: int = 0,
               tap: object = None) -> UdpFaultLink:
    link = UdpFaultLink(LinkConfig("test", target.port, seed=seed), FaultSchedule(faults),
                        clock=clock, tap=tap)  # type: ignore[arg-type]
    return link.start()


def send(client: Peer, link: UdpFaultLink, datagrams: list[bytes],
         pause_s: float = 0.0005) -> None:
    for data in datagrams:
        client.sock.sendto(data, ("127.0.0.1", link.port))
        time.sleep(pause_s)  # keep the order the kernel delivers in


def wait_received(link: UdpFaultLink, count: int, timeout_s: float = 5.0) -> None:
    """Until the link's thread has taken `count` datagrams (before the test moves its clock
    or schedule on: the thread may lag behind the sender on a busy machine)."""
    deadline = time.monotonic() + timeout_s
    while link.counters["forward received"] < count:
        assert time.monotonic() < deadline, f"the link took {link.counters} only"
        time.sleep(0.005)


def numbered(n: int) -> list[bytes]:
    return [i.to_bytes(4, "big") + bytes(12) for i in range(n)]


def test_without_faults_every_datagram_arrives_unchanged_and_in_order(
        target: Peer, client: Peer) -> None:
    with start_link(target) as link:
        send(client, link, numbered(50))
        got = target.received(50)
    assert got == numbered(50)
    assert link.counters["forward received"] == link.counters["forward forwarded"] == 50


def test_replies_from_the_target_go_back_to_the_last_client(target: Peer,
                                                            client: Peer) -> None:
    with start_link(target) as link:
        send(client, link, [b"heartbeat?"])
        target.sock.settimeout(2.0)
        data, proxy_addr = target.sock.recvfrom(100)
        assert data == b"heartbeat?" and proxy_addr[0] == "127.0.0.1"
        target.sock.sendto(b"HEARTBEAT", proxy_addr)
        assert client.received(1) == [b"HEARTBEAT"]
    assert link.counters["reply forwarded"] == 1


def test_the_target_socket_hears_only_the_target(target: Peer, client: Peer) -> None:
    stranger = Peer()
    try:
        with start_link(target) as link:
            send(client, link, [b"x"])
            target.sock.settimeout(2.0)
            _, proxy_addr = target.sock.recvfrom(100)
            stranger.sock.sendto(b"spoof", proxy_addr)
            assert client.received(1, quiet_s=0.3) == []  # connect()ed: dropped by the kernel
    finally:
        stranger.sock.close()


def test_a_blackout_drops_everything_in_its_window_only(target: Peer, client: Peer) -> None:
    clock = SimClock()
    clock.observe(0.0)
    with start_link(target, Fault("blackout", 1.0, 0.5), clock=clock) as link:
        send(client, link, numbered(5))
        wait_received(link, 5)
        clock.observe(1.2)
        send(client, link, numbered(5))
        wait_received(link, 10)
        clock.observe(1.5)
        send(client, link, [b"after"])
        got = target.received(11)
    assert got == [*numbered(5), b"after"]
    assert link.counters["forward blackout"] == 5


def test_random_loss_drops_about_its_probability_and_is_repeatable(
        target: Peer, client: Peer) -> None:
    kept = []
    for _ in range(2):
        with start_link(target, Fault("loss", -1.0, probability=0.2), seed=7) as link:
            got: list[bytes] = []
            for batch in range(5):  # never more than a socket buffer's worth in flight
                send(client, link, numbered(500)[100 * batch:100 * (batch + 1)])
                got += target.received(100, quiet_s=0.2)
            kept.append(got)
        assert link.counters["forward lost"] + len(kept[-1]) == 500
    assert kept[0] == kept[1]  # same seed, same datagrams: same drops
    assert 0.14 <= 1 - len(kept[0]) / 500 <= 0.26


def test_corruption_flips_the_asked_number_of_bytes(target: Peer, client: Peer) -> None:
    original = bytes(range(16))
    with start_link(target, Fault("corrupt", -1.0, flips=2)) as link:
        send(client, link, [original] * 20)
        got = target.received(20)
    assert len(got) == 20 and link.counters["forward corrupted"] == 20
    for data in got:
        assert len(data) == 16
        assert sum(a != b for a, b in zip(data, original, strict=True)) == 2


def test_truncation_cuts_datagrams_short_with_its_probability(target: Peer,
                                                             client: Peer) -> None:
    original = bytes(range(16))
    with start_link(target, Fault("truncate", -1.0, probability=0.5), seed=3) as link:
        send(client, link, [original] * 60)
        got = target.received(60)
    cut = [d for d in got if d != original]
    assert len(got) == 60 and len(cut) == link.counters["forward truncated"]
    assert 15 <= len(cut) <= 45
    assert all(len(d) < 16 and original.startswith(d) for d in cut)


def test_duplication_sends_each_datagram_twice(target: Peer, client: Peer) -> None:
    with start_link(target, Fault("duplicate", -1.0)) as link:
        send(client, link, numbered(3))
        got = target.received(10)
    assert got == [d for d in numbered(3) for _ in range(2)]
    assert link.counters["forward duplicated"] == 3


def test_reordering_holds_a_datagram_behind_the_next_ones(target: Peer, client: Peer) -> None:
    clock = SimClock()
    clock.observe(0.0)
    with start_link(target, Fault("reorder", 0.0, 0.5, hold=2), clock=clock) as link:
        send(client, link, numbered(1))  # held behind the next two
        wait_received(link, 1)
        clock.observe(1.0)  # the reorder window is over: the rest pass at once
        send(client, link, numbered(4)[1:])
        got = target.received(4)
    assert [int.from_bytes(d[:4], "big") for d in got] == [1, 2, 0, 3]
    assert link.counters["forward reordered"] == 1


def test_a_held_datagram_is_flushed_when_traffic_stops(target: Peer, client: Peer) -> None:
    with start_link(target, Fault("reorder", -1.0, hold=5)) as link:
        send(client, link, [b"lonely"])
        assert target.received(1, quiet_s=1.0) == [b"lonely"]


def test_faults_may_be_added_while_the_link_runs(target: Peer, client: Peer) -> None:
    with start_link(target) as link:
        send(client, link, [b"a"])
        wait_received(link, 1)
        link.schedule.add(Fault("blackout", -1.0))
        send(client, link, [b"b"])
        got = target.received(2)
    assert got == [b"a"]


def test_the_vicon_tap_reads_simulated_time_off_frame_numbers(target: Peer,
                                                              client: Peer) -> None:
    clock = SimClock()
    frames = [vicon.encode(vicon.ViconPacket(n, (vicon.ViconObject.occluded_object("uav"),)))
              for n in (1190, 1205, 1215)]  # 11.90 s, 12.05 s, 12.15 s at 100 Hz
    with start_link(target, Fault("blackout", 12.0, 0.1), clock=clock,
                    tap=vicon_frame_tap(clock.observe, 100.0)) as link:
        send(client, link, [*frames, b"\x01"])  # a runt datagram leaves the clock alone
        got = target.received(4, quiet_s=0.3)
    assert got == [frames[0], frames[2], b"\x01"]
    assert clock() == pytest.approx(12.15)


def test_a_target_that_is_not_up_is_counted_not_fatal(client: Peer) -> None:
    gone = Peer()
    port = gone.port
    gone.sock.close()
    with UdpFaultLink(LinkConfig("down", port)).start() as link:
        send(client, link, numbered(20))
        time.sleep(0.3)
        assert link.running  # ICMP "port unreachable" did not end the link's thread
    assert link.counters["forward received"] == 20


def test_a_port_in_use_is_a_clear_error(target: Peer) -> None:
    with pytest.raises(ProxyError, match=r"cannot bind 127\.0\.0\.1:"):
        UdpFaultLink(LinkConfig("clash", target.port, listen_port=target.port))


def test_links_bind_to_loopback_by_default(target: Peer, client: Peer) -> None:
    with start_link(target) as link:
        assert link.address == f"127.0.0.1:{link.port}"
        send(client, link, [b"x"])
        target.sock.settimeout(2.0)
        assert target.sock.recvfrom(10)[1][0] == "127.0.0.1"  # the forwarding socket too


def test_a_proxy_starts_and_stops_its_links_together(target: Peer, client: Peer) -> None:
    with FaultProxy([UdpFaultLink(LinkConfig("a", target.port)),
                     UdpFaultLink(LinkConfig("b", target.port))]) as proxy:
        send(client, proxy["a"], [b"1"])
        send(client, proxy["b"], [b"2"])
        assert sorted(target.received(2)) == [b"1", b"2"]
        with pytest.raises(ValueError, match="two proxy links named 'a'"):
            proxy.add(UdpFaultLink(LinkConfig("a", target.port)))
    assert proxy.counters()["a"]["forward forwarded"] == 1


@pytest.mark.parametrize("length, flips", [(0, 1), (1, 3), (16, 1), (16, 16), (1024, 5)])
def test_flip_bytes_changes_exactly_min_flips_length_bytes(length: int, flips: int) -> None:
    data = bytes(random.Random(length).randrange(256) for _ in range(length))
    out = flip_bytes(data, flips, random.Random(1))
    assert len(out) == length
    assert sum(a != b for a, b in zip(out, data, strict=True)) == min(flips, length)
