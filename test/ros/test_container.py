"""ros.container in-process: real nodes exchange topics in one process on one executor and
one /clock subscription; a node that raises out of a callback is reported and restarted by
its policy while the others run on; kills; a clean shutdown frees what the nodes held."""

from __future__ import annotations

import socket
import time
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from uav_corridor.graph.container_file import ContainerFile, MemberSpec
from uav_corridor.graph.runner import merged_parameters
from uav_corridor.graph.spec import NodeEntry
from uav_corridor.protocols import vicon
from uav_corridor.ros import qos, topics
from uav_corridor.ros.container import Container, ContainerEvent
from uav_corridor.util.paths import config_dir


def member(tmp_path: Path, executable: str, parameters: dict[str, Any], restart: str = "never",
           required: bool = True, max_restarts: int = 3) -> MemberSpec:
    """A member with the node's config file and `parameters`, as the graph runner makes it."""
    entry = NodeEntry(executable, executable, "", (config_dir() / f"{executable}.yaml",),
                      parameters)
    path = tmp_path / f"{executable}.params.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": merged_parameters(
        entry, use_sim_time=True)}}))
    return MemberSpec(executable, executable, ("-r", f"__node:={executable}", "--params-file",
                                               str(path)), restart, max_restarts, required)


class Rig:
    """A container of mocap_bridge + velocity_observer, a probe node on the same executor
    that publishes /clock and collects /state/odometry, and a Vicon sender."""

    def __init__(self, tmp_path: Path, context: Any, udp_port: int, executor: str = "events",
                 share_clock: bool = True, restart: str = "on-failure",
                 required: bool = True) -> None:
        self.events: list[ContainerEvent] = []
        spec = ContainerFile("control", (
            member(tmp_path, "mocap_bridge", {"port": udp_port,
                                              "stream": {"stamp_mode": "frame_number"}}),
            member(tmp_path, "velocity_observer", {"predict_after_s": 0.0,
                                                   "command": {"enabled": False}},
                   restart=restart, required=required)), share_clock)
        self.container = Container(spec, context, self.events.append, executor)
        self.container.start()
        self.probe = Node("probe", context=context)
        self.container.executor.add_node(self.probe)
        self.odometry: list[Odometry] = []
        self.probe.create_subscription(Odometry, topics.ODOMETRY, self.odometry.append,
                                       qos.STATE)
        self.clock = self.probe.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.port = udp_port
        self.frame = 100

    def send_pose(self) -> None:
        """One Vicon frame (100 Hz numbering) and the /clock of its time."""
        self.frame += 1
        t_ns = self.frame * 10_000_000
        self.clock.publish(Clock(clock=Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)))
        packet = vicon.ViconPacket(self.frame, (vicon.ViconObject(
            "uav", (1000.0 + self.frame, 0.0, 500.0), (0.0, 0.0, 0.0)),))
        self.sock.sendto(vicon.encode(packet), ("127.0.0.1", self.port))

    def spin_until(self, predicate: Any, timeout_s: float = 30.0, feed: bool = True) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate():
                return True
            if feed:
                self.send_pose()
            self.container.spin_once(0.02)
        return predicate()

    def kinds(self, name: str) -> list[tuple[str, int | None]]:
        return [(e.kind, e.exit_code) for e in self.events if e.name == name]

    def close(self) -> None:
        if self.container.executor is None:
            return
        self.sock.close()
        self.container.executor.remove_node(self.probe)
        self.probe.destroy_node()
        self.container.shutdown()


@pytest.fixture
def rig_factory(tmp_path: Path, ros_context: Any, udp_port: int) -> Iterator[Any]:
    made: list[Rig] = []

    def make(**kwargs: Any) -> Rig:
        rig = Rig(tmp_path, ros_context, udp_port, **kwargs)
        made.append(rig)
        return rig

    yield make
    for rig in made:
        rig.close()


def crash_on_next_pose(node: Node) -> None:
    """Make the node's pose subscription raise, as a bug in its callback would."""
    def boom(self: Node, _msg: Any) -> None:
        raise RuntimeError(f"bug in {self.get_name()}")

    for sub in node.subscriptions:
        if sub.topic_name.endswith("/pose"):
            sub.callback = types.MethodType(boom, node)


@pytest.mark.parametrize("executor", ["events", "single"])
def test_nodes_exchange_topics_in_one_process(rig_factory: Any, executor: str) -> None:
    rig = rig_factory(executor=executor)
    assert rig.container.executor_kind == executor
    assert [e.kind for e in rig.events] == ["started", "started"]
    assert rig.spin_until(lambda: len(rig.odometry) >= 5)
    # mocap_bridge -> velocity_observer -> probe, all in this process; stamps are the poses'
    assert rig.odometry[-1].header.stamp.sec >= 1
    assert rig.odometry[-1].pose.pose.position.x > 1.0


@pytest.mark.parametrize("share_clock, subscribers", [(True, 1), (False, 2)])
def test_one_clock_subscription_per_container(rig_factory: Any, share_clock: bool,
                                             subscribers: int) -> None:
    rig = rig_factory(share_clock=share_clock)
    assert rig.spin_until(lambda: rig.probe.count_subscribers(topics.CLOCK) == subscribers)
    assert rig.spin_until(lambda: len(rig.odometry) >= 3)
    observer = rig.container.members["velocity_observer"].node
    # the shared source sets the members' clocks: they follow /clock all the same
    assert rig.spin_until(lambda: observer.get_clock().now().nanoseconds
                          >= (rig.frame - 5) * 10_000_000)
    assert observer.get_clock().now().nanoseconds < 10**12  # sim time, not since 1970


@pytest.mark.parametrize("executor", ["events", "single"])
def test_a_node_that_raises_is_reported_and_restarted(rig_factory: Any, executor: str) -> None:
    rig = rig_factory(executor=executor, restart="on-failure")
    assert rig.spin_until(lambda: len(rig.odometry) >= 3)
    first = rig.container.members["velocity_observer"].node
    crash_on_next_pose(first)
    assert rig.spin_until(lambda: ("restarted", 1) in rig.kinds("velocity_observer"))
    assert rig.kinds("velocity_observer")[-3:] == [("exited", 1), ("started", None),
                                                   ("restarted", 1)]
    assert "RuntimeError: bug in velocity_observer" in \
        next(e.detail for e in rig.events if e.kind == "exited")
    second = rig.container.members["velocity_observer"].node
    assert second is not None and second is not first
    before = len(rig.odometry)
    assert rig.spin_until(lambda: len(rig.odometry) >= before + 3)  # the new one works
    assert rig.kinds("mocap_bridge") == [("started", None)]  # the other never stopped


def test_a_required_node_without_restarts_fails_and_the_others_run_on(
        rig_factory: Any) -> None:
    rig = rig_factory(restart="never", required=True)
    assert rig.spin_until(lambda: len(rig.odometry) >= 3)
    crash_on_next_pose(rig.container.members["velocity_observer"].node)
    assert rig.spin_until(lambda: ("failed", 1) in rig.kinds("velocity_observer"))
    assert rig.container.alive() == ["mocap_bridge"]
    status = rig.container._status(0.0)
    assert "not running: velocity_observer" in status[1]
    assert "RuntimeError" in status[2]["velocity_observer"]


def test_a_killed_node_is_restarted_by_its_policy(rig_factory: Any) -> None:
    rig = rig_factory(restart="on-failure")
    assert rig.spin_until(lambda: len(rig.odometry) >= 3)
    assert rig.container.kill("velocity_observer")
    assert rig.kinds("velocity_observer")[-1] == ("exited", -9)
    # built again in a thread of its own (the others run on meanwhile), then joins
    assert rig.spin_until(lambda: ("restarted", -9) in rig.kinds("velocity_observer"))
    assert rig.kinds("velocity_observer")[-3:] == [("exited", -9), ("started", None),
                                                   ("restarted", -9)]
    before = len(rig.odometry)
    assert rig.spin_until(lambda: len(rig.odometry) >= before + 3)


def test_a_node_that_cannot_start_is_reported_with_code_2(
        tmp_path: Path, ros_context: Any, udp_port: int) -> None:
    events: list[ContainerEvent] = []
    bad = member(tmp_path, "mocap_bridge", {"port": udp_port})
    bad = MemberSpec(bad.executable, bad.name, (*bad.ros_args, "-p", "port:=0"))
    container = Container(ContainerFile("c", (bad,)), ros_context, events.append)
    try:
        container.start()
        assert [(e.kind, e.exit_code) for e in events] == [("exited", 2), ("failed", 2)]
        assert "out of range" in events[0].detail or "port" in events[0].detail
        assert container.alive() == []
    finally:
        container.shutdown()


def test_shutdown_destroys_the_nodes_and_frees_their_sockets(rig_factory: Any,
                                                            udp_port: int) -> None:
    rig = rig_factory()
    assert rig.spin_until(lambda: len(rig.odometry) >= 1)
    rig.close()
    assert rig.container.alive() == [] and rig.container.node is None
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", udp_port))  # mocap_bridge's port is free again
