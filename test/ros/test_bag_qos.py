"""offered_qos_profiles as rosbag2 stores them, and the recorder/player QoS adaptation."""

from __future__ import annotations

import pytest
import yaml
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from uav_corridor.bag.errors import BagFormatError
from uav_corridor.ros import bag_qos, qos

PROFILES = {"SENSOR_DATA": qos.SENSOR_DATA, "MOCAP": qos.MOCAP, "STATE": qos.STATE,
            "COMMAND": qos.COMMAND, "LATCHED": qos.LATCHED}


def _same(a: QoSProfile, b: QoSProfile) -> bool:
    return (a.history, a.depth, a.reliability, a.durability, a.deadline.nanoseconds,
            a.lifespan.nanoseconds, a.liveliness, a.liveliness_lease_duration.nanoseconds) == (
        b.history, b.depth, b.reliability, b.durability, b.deadline.nanoseconds,
        b.lifespan.nanoseconds, b.liveliness, b.liveliness_lease_duration.nanoseconds)


@pytest.mark.parametrize("name", PROFILES)
def test_project_profiles_round_trip(name: str) -> None:
    text = bag_qos.profiles_to_yaml([PROFILES[name]])
    (back,) = bag_qos.profiles_from_yaml(text)
    assert _same(back, PROFILES[name])


def test_written_with_rmw_policy_names() -> None:
    (entry,) = yaml.safe_load(bag_qos.profiles_to_yaml([qos.LATCHED]))
    assert entry["history"] == "keep_last"
    assert entry["reliability"] == "reliable"
    assert entry["durability"] == "transient_local"
    assert entry["liveliness"] == "system_default"
    assert entry["deadline"] == {"sec": 0, "nsec": 0}
    assert set(entry) == {"history", "depth", "reliability", "durability", "deadline",
                          "lifespan", "liveliness", "liveliness_lease_duration",
                          "avoid_ros_namespace_conventions"}


def test_reads_version_8_integer_policies_and_foxy_infinity() -> None:
    text = ("- history: 3\n  depth: 0\n  reliability: 2\n  durability: 1\n"
            "  deadline: {sec: 2147483647, nsec: 4294967295}\n  lifespan: {sec: 0, nsec: 5}\n"
            "  liveliness: 1\n  liveliness_lease_duration: {sec: 1, nsec: 0}\n"
            "  avoid_ros_namespace_conventions: false\n")
    (p,) = bag_qos.profiles_from_yaml(text)
    assert p.reliability == ReliabilityPolicy.BEST_EFFORT
    assert p.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert p.history == HistoryPolicy.KEEP_LAST and p.depth == bag_qos.DEFAULT_DEPTH
    assert p.deadline.nanoseconds == bag_qos.INFINITE_NS
    assert p.lifespan.nanoseconds == 5
    assert p.liveliness_lease_duration.nanoseconds == 1_000_000_000


@pytest.mark.parametrize("text", ["{a: 1}", "- {history: keep_last}", "- [1, 2]",
                                  "- history: sideways\n  depth: 1\n  reliability: reliable\n"
                                  "  durability: volatile\n  deadline: {sec: 0, nsec: 0}\n"
                                  "  lifespan: {sec: 0, nsec: 0}\n  liveliness: automatic\n"
                                  "  liveliness_lease_duration: {sec: 0, nsec: 0}\n", ": :"])
def test_malformed_profiles_raise(text: str) -> None:
    with pytest.raises(BagFormatError, match="malformed offered_qos_profiles"):
        bag_qos.profiles_from_yaml(text)


def test_empty_means_no_publisher_seen() -> None:
    assert bag_qos.profiles_to_yaml([]) == ""
    assert bag_qos.profiles_from_yaml("") == []


@pytest.mark.parametrize(("offers", "reliability", "durability"), [
    ([qos.STATE, qos.COMMAND], ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
    ([qos.STATE, qos.SENSOR_DATA], ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE),
    ([qos.LATCHED], ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL),
    ([qos.LATCHED, qos.STATE], ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
    ([], ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE),
])
def test_request_connects_to_every_publisher(offers: list[QoSProfile], reliability: int,
                                             durability: int) -> None:
    request = bag_qos.request_for_offers(offers, depth=100)
    assert (request.reliability, request.durability, request.depth) == (
        reliability, durability, 100)


def test_player_offers_the_recorded_profile_when_publishers_agreed() -> None:
    offer = bag_qos.offer_for_recorded([qos.MOCAP, qos.MOCAP])
    assert offer.reliability == ReliabilityPolicy.BEST_EFFORT
    assert offer.depth == bag_qos.DEFAULT_DEPTH  # history is not part of compatibility
    latched = bag_qos.offer_for_recorded([qos.LATCHED])
    assert latched.durability == DurabilityPolicy.TRANSIENT_LOCAL


def test_player_falls_back_to_reliable_default_when_publishers_disagree() -> None:
    offer = bag_qos.offer_for_recorded([qos.MOCAP, qos.STATE])
    assert offer.reliability == ReliabilityPolicy.RELIABLE
    assert offer.durability == DurabilityPolicy.VOLATILE
    deadline = QoSProfile(depth=1, deadline=Duration(seconds=1))
    assert bag_qos.offer_for_recorded([qos.COMMAND, deadline]).deadline.nanoseconds == 0
