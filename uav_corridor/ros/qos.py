"""The named QoS profiles of the graph (docs/ARCHITECTURE.md lists which topic uses which)."""

from __future__ import annotations

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: Camera images and camera_info: best effort, keep last 5 (rclpy's sensor-data profile).
SENSOR_DATA: QoSProfile = qos_profile_sensor_data

#: Mocap poses: best effort (a lost datagram is not worth re-sending), keep last 10. The
#: depth is a subscriber's queue: poses published back to back (a burst after a network
#: stall) must each reach the filter in order, not overwrite each other before the executor
#: takes them. At 100 Hz, 10 poses are 0.1 s, the controller's stale-odometry limit.
MOCAP: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

#: Newest-only processing input (vision pipeline stages): best effort, depth 1.
LATEST_ONLY: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

#: State estimates and vision results: reliable, keep last 10.
STATE: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: Commands to the vehicle: reliable, depth 1 (only the newest command matters).
COMMAND: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)

#: Diagnostics: reliable, keep last 10 (as diagnostic_aggregator expects).
DIAGNOSTICS: QoSProfile = STATE

#: Latched configuration-like topics (late joiners get the last message).
LATCHED: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: A latched topic whose every change matters, not just the latest (the controller's phase:
#: "starting" then "hover" are published back to back after a restart, often before the
#: subscribers have matched the new publisher): as a publisher it keeps its last 10 messages
#: for late joiners, as a subscriber it queues 10 the executor has not taken yet. Compatible
#: with LATCHED on the other side (a LATCHED subscriber then gets the newest only).
PHASES: QoSProfile = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: /clock publisher: reliable depth 1 (matches rclpy's best-effort time-source subscription
#: and reliable subscribers alike).
CLOCK: QoSProfile = COMMAND
