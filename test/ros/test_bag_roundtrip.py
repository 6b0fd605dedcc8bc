"""Round trip: every project type recorded from live topics, played back, arrives equal."""

from __future__ import annotations

import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from uav_corridor.bag import definitions
from uav_corridor.bag.reader import BagReader
from uav_corridor.ros import qos
from uav_corridor.ros.bag_player import BagPlayer
from uav_corridor.ros.bag_qos import profiles_from_yaml
from uav_corridor.ros.bag_recorder import BagRecorder
from uav_corridor.ros.testing import node_parameters
from uav_corridor.tools.samples.messages import project_messages

PREFIX = "/rt"  # keeps the test's /clock and /diagnostics apart from the nodes' own
ROUNDS = 8
PERIOD_S = 0.02
#: The QoS each topic is published with in the graph (docs/ARCHITECTURE.md).
TOPIC_QOS = {"/camera/image_raw": qos.SENSOR_DATA, "/camera/camera_info": qos.SENSOR_DATA,
             "/mocap/uav/pose": qos.MOCAP, "/cmd/attitude_thrust": qos.COMMAND,
             "/controller/phase": qos.LATCHED, "/clock": qos.CLOCK}


def _qos(topic: str) -> QoSProfile:
    return TOPIC_QOS.get(topic, qos.STATE)


def _receiver_qos(topic: str) -> QoSProfile:
    """A deep subscription compatible with the topic's publisher (no drops in the test)."""
    return QoSProfile(depth=100, reliability=_qos(topic).reliability,
                      durability=_qos(topic).durability)


def _record(executor: Any, spin_until: Any, bag: Path) -> dict[str, list[Any]]:
    """Publish ROUNDS of every project type under PREFIX while bag_recorder records them."""
    source = Node("rt_source", context=executor.context)
    executor.add_node(source)
    samples = project_messages(0, 0)
    pubs = {topic: source.create_publisher(type(msg), PREFIX + topic, _qos(topic))
            for topic, msg in samples.items()}
    recorder = BagRecorder(context=executor.context, parameter_overrides=node_parameters(
        "bag_recorder", output=str(bag), regex=f"^{PREFIX}/", discovery_period_s=0.1))
    executor.add_node(recorder)
    assert spin_until(lambda: all(p.get_subscription_count() for p in pubs.values()), 15)
    sent: dict[str, list[Any]] = defaultdict(list)
    for i in range(ROUNDS):
        for topic, msg in project_messages(i, time.time_ns()).items():
            pubs[topic].publish(msg)
            sent[topic].append(msg)
        spin_until(lambda: False, PERIOD_S)
    assert spin_until(lambda: recorder.recorder.stats().received
                      >= ROUNDS * len(samples) + 1, 10)  # + the camera mount's /tf_static
    for node in (recorder, source):  # the latched source must not answer the player's sinks
        executor.remove_node(node)
        node.destroy_node()
    return sent


def test_every_type_recorded_live_and_played_back_arrives_equal_in_order(
        executor: Any, spin_until: Any, tmp_path: Path) -> None:
    bag = tmp_path / "roundtrip"
    sent = _record(executor, spin_until, bag)

    reader = BagReader(bag)
    summary = reader.summary()
    assert not summary.problems
    recorded = {t.name: t for t in summary.topics if t.name != "/tf_static"}  # camera mount
    assert set(recorded) == {PREFIX + t for t in sent}
    for topic, msgs in sent.items():
        info = recorded[PREFIX + topic]
        assert info.type_name == definitions.type_name_of(msgs[0])
        assert info.message_count == ROUNDS
        (offered,) = profiles_from_yaml(info.offered_qos_profiles)  # one publisher each
        assert offered.reliability == _qos(topic).reliability
        assert offered.durability == _qos(topic).durability
    by_topic: dict[str, list[Any]] = defaultdict(list)
    for topic, msg, _ in reader.read():
        by_topic[topic].append(msg)
    assert {t[len(PREFIX):]: m for t, m in by_topic.items()} == sent

    sink = Node("rt_sink", context=executor.context)
    executor.add_node(sink)
    arrivals: dict[str, list[tuple[float, Any]]] = defaultdict(list)
    for topic, msgs in sent.items():
        sink.create_subscription(
            type(msgs[0]), PREFIX + topic,
            lambda m, t=topic: arrivals[t].append((time.monotonic(), m)), _receiver_qos(topic))
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), delay_s=1.5, exit_when_done=False,
        publish_clock=False))
    executor.add_node(player)
    assert spin_until(lambda: player.finished.is_set()
                      and sum(map(len, arrivals.values())) >= ROUNDS * len(sent), 30)
    assert player.completed and not player.problems

    for topic, msgs in sent.items():
        assert [m for _, m in arrivals[topic]] == msgs, topic  # equal and in order
    # Timing at rate 1: no message is published before its recorded offset from the start.
    logs = {t[len(PREFIX):]: [raw.log_time_ns for raw in BagReader(bag).messages([t])]
            for t in recorded}
    start_ns = summary.start_ns
    for topic, items in arrivals.items():
        for (arrived_s, _), log_ns in zip(items, logs[topic], strict=True):
            assert arrived_s - player.started_at_s >= (log_ns - start_ns) * 1e-9 - 1e-4


def test_player_publishes_the_bag_clock_for_sim_time_consumers(
        executor: Any, spin_until: Any, tmp_path: Path) -> None:
    bag = tmp_path / "clock"
    _record(executor, spin_until, bag)
    summary = BagReader(bag).summary()
    consumer = Node("sim_time_consumer", context=executor.context,
                    parameter_overrides=[Parameter("use_sim_time", value=True)])
    executor.add_node(consumer)
    clocks: list[int] = []
    consumer.create_subscription(
        type(project_messages(0, 0)["/clock"]), "/clock",
        lambda m: clocks.append(m.clock.sec * 1_000_000_000 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), delay_s=1.0, exit_when_done=False, rate=2.0))
    executor.add_node(player)
    assert spin_until(lambda: player.finished.is_set() and clocks
                      and clocks[-1] >= summary.end_ns - 10_000_000, 30)
    assert clocks == sorted(clocks)
    assert summary.start_ns <= clocks[0] and clocks[-1] <= summary.end_ns
    now_ns = consumer.get_clock().now().nanoseconds
    assert summary.start_ns <= now_ns <= summary.end_ns  # the node runs on bag time
    # the bag's own /rt/clock topic is still played (only a recorded /clock is replaced)
    assert any(t.source == f"{PREFIX}/clock" for t in player.playback.topics)


def test_filter_and_remap_at_full_speed(executor: Any, spin_until: Any,
                                        tmp_path: Path) -> None:
    bag = tmp_path / "remap"
    sent = _record(executor, spin_until, bag)
    sink = Node("remap_sink", context=executor.context)
    executor.add_node(sink)
    got: dict[str, list[Any]] = defaultdict(list)
    pose_type = type(sent["/mocap/uav/pose"][0])
    for name in ("/replayed/pose", f"{PREFIX}/mocap/uav/pose", f"{PREFIX}/vision/corridor_pose"):
        sink.create_subscription(pose_type, name, lambda m, n=name: got[n].append(m),
                                 _receiver_qos("/mocap/uav/pose"))
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), delay_s=1.0, exit_when_done=False, rate=0.0,
        topics=[f"{PREFIX}/mocap/uav/pose"],
        remap=[f"{PREFIX}/mocap/uav/pose:=/replayed/pose"]))
    executor.add_node(player)
    assert spin_until(lambda: len(got["/replayed/pose"]) >= ROUNDS, 30)
    spin_until(lambda: False, 0.3)
    assert got["/replayed/pose"] == sent["/mocap/uav/pose"]
    assert not got[f"{PREFIX}/mocap/uav/pose"] and not got[f"{PREFIX}/vision/corridor_pose"]
    assert player.published == ROUNDS
