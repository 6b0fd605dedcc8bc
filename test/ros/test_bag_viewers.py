"""Viewer-ready bags: what reliable subscribers (RViz's default) get from bag_player, with the
recorded QoS and with `reliability_override: reliable` (`bag play --reliable`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from uav_corridor.bag.writer import BagWriter
from uav_corridor.ros import qos
from uav_corridor.ros.bag_player import BagPlayer
from uav_corridor.ros.bag_qos import profiles_to_yaml
from uav_corridor.ros.testing import node_parameters
from uav_corridor.tools.samples.messages import pose_message

T0_NS = 1_704_067_200_000_000_000
N = 40
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _bag(path: Path) -> None:
    """/mocap/uav/pose offered best effort (as mocap_bridge does), /state/odometry
    reliable (as velocity_observer does)."""
    with BagWriter(path) as writer:
        writer.add_topic("/mocap/uav/pose", "geometry_msgs/msg/PoseStamped",
                         profiles_to_yaml([qos.MOCAP]))
        writer.add_topic("/state/odometry", "nav_msgs/msg/Odometry",
                         profiles_to_yaml([qos.STATE]))
        for i in range(N):
            t_ns = T0_NS + i * 10_000_000
            writer.write_message("/mocap/uav/pose", pose_message(i, t_ns), t_ns)
            odom = Odometry()
            odom.pose.pose.position.x = float(i)
            writer.write_message("/state/odometry", odom, t_ns + 1)


@pytest.mark.parametrize(("override", "poses"), [("", 0), ("reliable", N)])
def test_reliable_subscribers_get_every_reliable_topic_and_best_effort_ones_on_request(
        executor: Any, spin_until: Any, tmp_path: Path, override: str, poses: int) -> None:
    bag = tmp_path / "viewer.mcap"
    _bag(bag)
    viewer = Node("viewer", context=executor.context)
    executor.add_node(viewer)
    got: dict[str, list[Any]] = {"pose": [], "odom": []}
    viewer.create_subscription(PoseStamped, "/mocap/uav/pose", got["pose"].append, RELIABLE)
    viewer.create_subscription(Odometry, "/state/odometry", got["odom"].append, RELIABLE)
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), rate=0.0, delay_s=1.0, exit_when_done=False,
        reliability_override=override))
    executor.add_node(player)
    assert spin_until(lambda: player.finished.is_set() and len(got["odom"]) == N
                      and len(got["pose"]) >= poses, 30)
    spin_until(lambda: False, 0.3)
    assert [m.pose.pose.position.x for m in got["odom"]] == [float(i) for i in range(N)]
    # best effort offered, reliable requested: no match (DDS's rule), unless overridden
    assert len(got["pose"]) == poses
