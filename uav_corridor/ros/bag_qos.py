"""QoS profiles in channel metadata, as rosbag2 stores them (`offered_qos_profiles`).

The value is a YAML list with one mapping per publisher the recorder saw. Jazzy's rosbag2
(metadata version 9) writes the policies as rmw's short names (`keep_last`, `reliable`,
`transient_local`, `automatic`, ...); older bags (version <= 8) hold the enum integers. Both
are read; the names are written. Durations are `{sec, nsec}`; the three "infinite" values
older RMW implementations reported are read as infinite, like rosbag2 does.

The adaptation rules are rosbag2's: a recorder requests reliable (or transient local) only
when every publisher offers it, so it connects to all of them; a player offers the recorded
profile when all publishers agreed on the compatibility-relevant policies, else the default.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import yaml
from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from uav_corridor.bag.errors import BagFormatError

#: rmw's RMW_DURATION_INFINITE (int64 max nanoseconds).
INFINITE_NS = 2**63 - 1
_FOXY_INFINITES = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                   divmod(0x7FFFFFFFFFFFFFFF, 1_000_000_000)}
#: History depth of publishers/subscriptions when the recorded profile has none (rmw reports
#: history UNKNOWN / depth 0 for remote endpoints).
DEFAULT_DEPTH = 10

_POLICIES: dict[str, type] = {
    "history": HistoryPolicy, "reliability": ReliabilityPolicy,
    "durability": DurabilityPolicy, "liveliness": LivelinessPolicy}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _duration_to_yaml(duration: Duration) -> dict[str, int]:
    sec, nsec = divmod(int(duration.nanoseconds), 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _duration_from_yaml(node: Any) -> Duration:
    sec, nsec = int(node["sec"]), int(node["nsec"])
    if (sec, nsec) in _FOXY_INFINITES:
        return Duration(nanoseconds=INFINITE_NS)
    return Duration(nanoseconds=min(sec * 1_000_000_000 + nsec, INFINITE_NS))


def profile_to_dict(profile: QoSProfile) -> dict[str, Any]:
    """One profile as rosbag2's YAML mapping (policy names, {sec, nsec} durations)."""
    out: dict[str, Any] = {}
    for key in ("history", "depth", "reliability", "durability", "deadline", "lifespan",
                "liveliness", "liveliness_lease_duration"):
        value = getattr(profile, key)
        if key in _POLICIES:
            out[key] = _POLICIES[key](int(value)).short_key
        elif key in _DURATIONS:
            out[key] = _duration_to_yaml(value)
        else:
            out[key] = int(value)
    out["avoid_ros_namespace_conventions"] = bool(profile.avoid_ros_namespace_conventions)
    return out


def profiles_to_yaml(profiles: Sequence[QoSProfile]) -> str:
    """The `offered_qos_profiles` string of a channel ("" when no publisher was seen)."""
    if not profiles:
        return ""
    return yaml.safe_dump([profile_to_dict(p) for p in profiles], sort_keys=False)


def _policy(cls: type, value: Any) -> Any:
    if isinstance(value, bool):
        raise ValueError(f"bad {cls.__name__} {value!r}")
    if isinstance(value, int):
        return cls(value)
    return cls[str(value).upper()]


def profile_from_dict(node: dict[str, Any]) -> QoSProfile:
    """A QoSProfile from one rosbag2 mapping (names or integers)."""
    history = _policy(HistoryPolicy, node["history"])
    depth = int(node.get("depth", 0))
    if history != HistoryPolicy.KEEP_ALL and (history != HistoryPolicy.KEEP_LAST or depth <= 0):
        history, depth = HistoryPolicy.KEEP_LAST, max(depth, DEFAULT_DEPTH)
    return QoSProfile(
        history=history, depth=depth,
        reliability=_policy(ReliabilityPolicy, node["reliability"]),
        durability=_policy(DurabilityPolicy, node["durability"]),
        deadline=_duration_from_yaml(node["deadline"]),
        lifespan=_duration_from_yaml(node["lifespan"]),
        liveliness=_policy(LivelinessPolicy, node["liveliness"]),
        liveliness_lease_duration=_duration_from_yaml(node["liveliness_lease_duration"]),
        avoid_ros_namespace_conventions=bool(node.get("avoid_ros_namespace_conventions",
                                                      False)))


def profiles_from_yaml(text: str) -> list[QoSProfile]:
    """Parse an `offered_qos_profiles` string; raises BagFormatError when malformed."""
    if not text.strip():
        return []
    try:
        nodes = yaml.safe_load(text)
        if not isinstance(nodes, list):
            raise TypeError("not a list")
        return [profile_from_dict(node) for node in nodes]
    except (yaml.YAMLError, TypeError, KeyError, ValueError) as exc:
        raise BagFormatError(f"malformed offered_qos_profiles: {exc}") from None


def request_for_offers(profiles: Sequence[QoSProfile], depth: int) -> QoSProfile:
    """The subscription profile that connects to every offering publisher (rosbag2's rule)."""
    reliable = bool(profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = bool(profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def _compat_key(p: QoSProfile) -> tuple[Any, ...]:
    return (p.reliability, p.durability, p.deadline.nanoseconds, p.liveliness,
            p.liveliness_lease_duration.nanoseconds)


def offer_for_recorded(profiles: Sequence[QoSProfile]) -> QoSProfile:
    """The publisher profile a player offers: the recorded one when all publishers agreed on
    the policies that decide compatibility, else reliable/volatile keep-last 10."""
    usable = bool(profiles) and profiles[0].reliability != ReliabilityPolicy.UNKNOWN and (
        profiles[0].durability != DurabilityPolicy.UNKNOWN)
    if usable and all(_compat_key(p) == _compat_key(profiles[0]) for p in profiles):
        first = profiles[0]
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=max(first.depth, DEFAULT_DEPTH),
            reliability=first.reliability, durability=first.durability,
            deadline=first.deadline, lifespan=first.lifespan, liveliness=first.liveliness,
            liveliness_lease_duration=first.liveliness_lease_duration)
    return QoSProfile(depth=DEFAULT_DEPTH, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
