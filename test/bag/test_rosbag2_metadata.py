"""The embedded rosbag2 metadata decodes exactly as rosbag2 Jazzy decodes version 9
(test/bag/rosbag2_jazzy.py is its decoder, ported): metadata.yaml and each file's record."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from std_msgs.msg import String

from uav_corridor.bag.metadata import METADATA_RECORD, dump_metadata
from uav_corridor.bag.writer import BagWriter, WriterOptions
from uav_corridor.ros import qos
from uav_corridor.ros.bag_qos import profiles_to_yaml
from uav_corridor.tools.samples.messages import pose_message

from . import rosbag2_jazzy as jazzy
from .conftest import T0_NS

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "corridor_flight.mcap"


def _records(path: Path) -> list[str]:
    with path.open("rb") as f:
        return [m.metadata["serialized_metadata"] for m in make_reader(f).iter_metadata()
                if m.name == METADATA_RECORD]


def _write(path: Path, options: WriterOptions | None = None) -> None:
    with BagWriter(path, options) as writer:
        writer.add_topic("/mocap/uav/pose", "geometry_msgs/msg/PoseStamped",
                         profiles_to_yaml([qos.MOCAP, qos.MOCAP]))
        writer.add_topic("/mission/phase", "std_msgs/msg/String", profiles_to_yaml([qos.LATCHED]))
        writer.add_topic("/unseen", "std_msgs/msg/String")  # no publisher seen: empty list
        for i in range(30):
            writer.write_message("/mocap/uav/pose", pose_message(i, T0_NS + i * 10_000_000),
                                 T0_NS + i * 10_000_000)
        writer.write_message("/mission/phase", String(data="hover"), T0_NS)


def _check(meta: jazzy.BagMetadata, pose_count: int) -> None:
    assert meta.version == 9 and meta.storage_identifier == "mcap"
    assert meta.ros_distro == "jazzy"
    topics = {t.name: t for t in meta.topics}
    pose = topics["/mocap/uav/pose"]
    assert pose.type == "geometry_msgs/msg/PoseStamped" and pose.serialization_format == "cdr"
    assert pose.message_count == pose_count and pose.type_description_hash.startswith("RIHS01_")
    assert len(pose.offered_qos_profiles) == 2
    best_effort = pose.offered_qos_profiles[0]
    assert (best_effort.reliability, best_effort.durability) == (
        jazzy.RELIABILITY["best_effort"], jazzy.DURABILITY["volatile"])
    assert (best_effort.history, best_effort.depth) == (jazzy.HISTORY["keep_last"],
                                                          qos.MOCAP.depth)
    (latched,) = topics["/mission/phase"].offered_qos_profiles
    assert (latched.reliability, latched.durability) == (
        jazzy.RELIABILITY["reliable"], jazzy.DURABILITY["transient_local"])
    # rclpy's policy values are rmw's
    assert latched.liveliness == int(qos.LATCHED.liveliness)
    assert best_effort.liveliness == int(qos.MOCAP.liveliness)
    assert topics["/unseen"].offered_qos_profiles == []


def test_single_file_record_decodes_as_jazzy_does(tmp_path: Path) -> None:
    path = tmp_path / "one.mcap"
    _write(path)
    (record,) = _records(path)
    meta = jazzy.read_mcap_record(record)
    _check(meta, 30)
    assert meta.relative_file_paths == ["one.mcap"] and meta.message_count == 31
    assert meta.custom_data["recorded_by"] == "uav_corridor"


def test_directory_metadata_and_every_split_file_decode_as_jazzy_does(tmp_path: Path) -> None:
    path = tmp_path / "split"
    _write(path, WriterOptions(max_file_duration_s=0.1))
    meta = jazzy.read_metadata_yaml((path / "metadata.yaml").read_text())
    _check(meta, 30)
    assert len(meta.relative_file_paths) == 3 == len(meta.files)
    assert sum(f["message_count"] for f in meta.files) == 31
    for rel in meta.relative_file_paths:
        (record,) = _records(path / rel)
        assert jazzy.read_mcap_record(record).relative_file_paths == [rel]


def test_channel_metadata_keeps_the_string_form(tmp_path: Path) -> None:
    path = tmp_path / "ch.mcap"
    _write(path)
    with path.open("rb") as f:
        channels = make_reader(f).get_summary().channels.values()
    for channel in channels:
        text = channel.metadata["offered_qos_profiles"]
        assert isinstance(text, str)
        profiles = jazzy.qos_vector_from_string(text, 9)
        assert len(profiles) == {"/mocap/uav/pose": 2, "/mission/phase": 1}.get(channel.topic, 0)


def test_the_version_8_string_form_under_version_9_is_refused_like_jazzy_does(
        tmp_path: Path) -> None:
    """What the bags held before: the decoder must fail on it, or this test proves nothing."""
    path = tmp_path / "old.mcap"
    _write(path)
    (record,) = _records(path)
    info = yaml.safe_load(record)
    for topic in info["topics_with_message_count"]:
        topic["topic_metadata"]["offered_qos_profiles"] = yaml.safe_dump(
            topic["topic_metadata"]["offered_qos_profiles"])
    with pytest.raises(jazzy.Rosbag2DecodeError, match="not a sequence"):
        jazzy.read_mcap_record(dump_metadata(info, wrapped=False))
    info["version"] = 8  # the same text is what version 8 expects
    assert len(jazzy.read_mcap_record(dump_metadata(info, wrapped=False)).topics) == 3


@pytest.mark.parametrize(("text", "match"), [
    ("version: 9\n", "no key 'storage_identifier'"),
    ("- 1\n", "no key 'version'"),
])
def test_the_decoder_is_strict(text: str, match: str) -> None:
    with pytest.raises(jazzy.Rosbag2DecodeError, match=match):
        jazzy.read_mcap_record(text)


def test_the_sample_bag_decodes_as_jazzy_does() -> None:
    (record,) = _records(SAMPLE)
    meta = jazzy.read_mcap_record(record)
    assert meta.version == 9 and meta.message_count > 5000
    assert all(t.offered_qos_profiles for t in meta.topics)
    assert sum(t.message_count for t in meta.topics) == meta.message_count
