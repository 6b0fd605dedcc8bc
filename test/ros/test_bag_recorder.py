"""bag_recorder: late topics, run-time types, latched topics, diagnostics, clean stop, kill."""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from std_msgs.msg import String

from uav_corridor.bag import tf_static
from uav_corridor.bag.reader import BagReader
from uav_corridor.ros import qos
from uav_corridor.ros.bag_qos import profiles_from_yaml
from uav_corridor.ros.bag_recorder import BagRecorder
from uav_corridor.ros.static_frames import DEFAULT_CAMERA_MOUNT
from uav_corridor.ros.testing import node_parameters
from uav_corridor.tools.samples.messages import image_message, pose_message


def _recorder(executor: Any, bag: Path, **overrides: Any) -> BagRecorder:
    node = BagRecorder(context=executor.context, parameter_overrides=node_parameters(
        "bag_recorder", output=str(bag), discovery_period_s=0.1, **overrides))
    executor.add_node(node)
    return node


def _stop(executor: Any, node: BagRecorder) -> None:
    executor.remove_node(node)
    node.destroy_node()


def test_topics_that_appear_later_are_recorded_with_their_runtime_type(
        executor: Any, spin_until: Any, tmp_path: Path) -> None:
    recorder = _recorder(executor, tmp_path / "late", regex="^/late/")
    spin_until(lambda: False, 0.3)  # the recorder is up before the topic exists
    source = Node("late_source", context=executor.context)
    executor.add_node(source)
    pub = source.create_publisher(Vector3Stamped, "/late/offset", qos.STATE)
    other = source.create_publisher(String, "/elsewhere", qos.STATE)
    assert spin_until(lambda: pub.get_subscription_count() > 0, 10)
    for i in range(5):
        msg = Vector3Stamped()
        msg.vector.y = float(i)
        pub.publish(msg)
        other.publish(String(data="not recorded"))
    assert spin_until(lambda: recorder.recorder.stats().received >= 5 + 1, 10)  # + tf_static
    _stop(executor, recorder)
    reader = BagReader(tmp_path / "late")
    summary = reader.summary()
    assert [(t.name, t.type_name, t.message_count) for t in summary.topics] == [
        ("/late/offset", "geometry_msgs/msg/Vector3Stamped", 5),
        ("/tf_static", "tf2_msgs/msg/TFMessage", 1)]
    # the camera mount, written with the first recorded message, readable without tf2_msgs
    (static,) = [m for m in reader.messages() if m.topic == "/tf_static"]
    assert tf_static.read_tf_message(static.data) == [tf_static.parse_transform(
        DEFAULT_CAMERA_MOUNT)]
    assert static.log_time_ns <= min(m.log_time_ns for m in reader.messages())
    (tf_topic,) = [t for t in summary.topics if t.name == "/tf_static"]
    (offered,) = profiles_from_yaml(tf_topic.offered_qos_profiles)
    assert offered.durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_latched_topic_is_requested_transient_local_and_its_last_message_recorded(
        executor: Any, spin_until: Any, tmp_path: Path) -> None:
    source = Node("latched_source", context=executor.context)
    executor.add_node(source)
    pub = source.create_publisher(String, "/latched/phase", qos.LATCHED)
    pub.publish(String(data="hover"))  # before the recorder exists
    recorder = _recorder(executor, tmp_path / "latched.mcap", topics=["/latched/phase"])
    assert spin_until(lambda: recorder.recorder.stats().received >= 1 + 1, 10)  # + tf_static
    _stop(executor, recorder)
    (topic,) = [t for t in BagReader(tmp_path / "latched.mcap").summary().topics
                if t.name == "/latched/phase"]
    (offered,) = profiles_from_yaml(topic.offered_qos_profiles)
    assert offered.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert [m.message.data for m in BagReader(tmp_path / "latched.mcap").read()] == ["hover"]


def test_diagnostics_report_what_was_written(executor: Any, spin_until: Any,
                                             tmp_path: Path) -> None:
    source = Node("diag_source", context=executor.context)
    executor.add_node(source)
    pub = source.create_publisher(type(pose_message(0, 0)), "/diag/pose", qos.MOCAP)
    reports: list[DiagnosticArray] = []
    source.create_subscription(DiagnosticArray, "/diagnostics", reports.append, qos.DIAGNOSTICS)
    recorder = _recorder(executor, tmp_path / "diag", topics=["/diag/pose"])
    assert spin_until(lambda: pub.get_subscription_count() > 0, 10)

    def written() -> int:
        for report in reports:
            for status in report.status:
                values = {kv.key: kv.value for kv in status.values}
                if status.name == "bag_recorder" and int(values.get("written", 0)) >= 3:
                    # R9: the gap and drop figures ride along (a 3-message topic has no rate)
                    assert (values["gaps"], values["dropped"]) == ("0", "0")
                    assert "longest gap s" in values and "gaps" in status.message
                    return int(values["written"])
        return 0

    for i in range(3):
        pub.publish(pose_message(i, 0))
        spin_until(lambda: False, 0.02)
    assert spin_until(lambda: written() >= 3, 10)
    _stop(executor, recorder)


def test_nothing_selected_records_nothing_and_creates_no_file(executor: Any, spin_until: Any,
                                                              tmp_path: Path) -> None:
    recorder = _recorder(executor, tmp_path / "idle")
    spin_until(lambda: False, 0.3)
    assert recorder.recorder.selection.empty
    _stop(executor, recorder)
    assert not (tmp_path / "idle").exists()


def _publish_until(executor: Any, spin_until: Any, bag: Path, n: int) -> None:
    """Publish n images + 3n poses at ~100 Hz once the recorder process subscribed."""
    source = Node("process_source", context=executor.context)
    executor.add_node(source)
    images = source.create_publisher(type(image_message(0, 0)), "/proc/image", qos.SENSOR_DATA)
    poses = source.create_publisher(type(pose_message(0, 0)), "/proc/pose", qos.MOCAP)
    assert spin_until(lambda: images.get_subscription_count() and poses.get_subscription_count(),
                      30), "the recorder process never subscribed"
    for i in range(n):
        images.publish(image_message(i, time.time_ns()))
        for _ in range(3):
            poses.publish(pose_message(i, time.time_ns()))
            spin_until(lambda: False, 0.01)


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_recorder_process_finishes_the_bag_on_sigint_and_sigterm(
        executor: Any, spin_until: Any, node_process: Any, tmp_path: Path, sig: int) -> None:
    bag = tmp_path / f"clean_{sig}"
    proc = node_process("bag_recorder", "-p", f"output:={bag}", "-p", "regex:=^/proc/",
                        "-p", "discovery_period_s:=0.1")
    _publish_until(executor, spin_until, bag, 20)
    spin_until(lambda: False, 0.5)
    proc.proc.send_signal(sig)
    assert proc.proc.wait(20) == 0, proc.output()
    reader = BagReader(bag)
    summary = reader.summary()
    assert not summary.problems  # footer, summary and metadata were written
    assert (bag / "metadata.yaml").exists()
    counts = {t.name: t.message_count for t in summary.topics}
    assert counts["/proc/image"] > 0 and counts["/proc/pose"] > 0
    assert "wrote" in proc.output()


@pytest.mark.slow
def test_recorder_killed_hard_leaves_complete_chunks_readable(
        executor: Any, spin_until: Any, node_process: Any, tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    proc = node_process("bag_recorder", "-p", f"output:={bag}", "-p", "regex:=^/proc/",
                        "-p", "discovery_period_s:=0.1", "-p", "max_chunk_age_s:=0.1")
    _publish_until(executor, spin_until, bag, 25)

    def on_disk() -> bool:  # both topics in complete chunks (max_chunk_age_s hands them over)
        counts = {t.name: t.message_count for f in bag.glob("*.mcap")
                  for t in BagReader(f).summary().topics}
        return counts.get("/proc/image", 0) > 0 and counts.get("/proc/pose", 0) > 0

    assert spin_until(on_disk, 30), proc.output()
    proc.proc.kill()
    proc.proc.wait(10)
    (mcap,) = bag.glob("*.mcap")
    reader = BagReader(mcap)
    summary = reader.summary()
    assert summary.problems and "truncated" in summary.problems[0]
    counts = {t.name: t.message_count for t in summary.topics}
    assert counts.get("/proc/image", 0) > 0 and counts.get("/proc/pose", 0) > 0
    # every message decodes but /tf_static, whose type (tf2_msgs) is not installed here
    assert sum(1 for _ in reader.read()) == summary.message_count - counts["/tf_static"]
