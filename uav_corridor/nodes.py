"""The node executables of the package: one per role, each `ros2 run uav_corridor <name>`."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class NodeSpec:
    """A node executable: its name (also the ROS node name) and what it does."""

    name: str
    summary: str

    @property
    def module(self) -> str:
        return f"uav_corridor.ros.{self.name}"

    def load(self) -> ModuleType:
        """The node's module (its `main`, `NODE` and `CONFIG`)."""
        return importlib.import_module(self.module)


NODES: tuple[NodeSpec, ...] = (
    NodeSpec("camera_node", "camera ingestion: V4L2, network stream, video file or images"),
    NodeSpec("vanishing_point_node", "line segments, vanishing points and camera rotation"),
    NodeSpec("corridor_pose_node", "principal corridor lines and lateral/vertical offset"),
    NodeSpec("visual_odometry_node", "tracked corners on the corridor's planes -> distance "
             "along it, attitude and offsets of base_link"),
    NodeSpec("mocap_bridge", "Vicon UDP object stream -> per-object PoseStamped"),
    NodeSpec("velocity_observer", "mocap pose -> position/velocity (observer or Kalman)"),
    NodeSpec("position_controller", "200 Hz position control -> attitude/thrust command"),
    NodeSpec("radio_bridge", "attitude/thrust command -> DSM2 or MAVLink radio link"),
    NodeSpec("mission_node", "the corridor mission: arm, take off, corridor, land"),
    NodeSpec("sim_node", "PyBullet vehicle, corridor and MOCA room behind real wire protocols"),
    NodeSpec("bag_recorder", "record topics to MCAP (rosbag2 layout)"),
    NodeSpec("bag_player", "play an MCAP bag back with its timing and /clock"),
    NodeSpec("foxglove_bridge", "the graph's topics live over the Foxglove WebSocket protocol"),
)


class UnknownNodeError(LookupError):
    """No node executable has that name."""


def find_node(name: str) -> NodeSpec:
    for spec in NODES:
        if spec.name == name:
            return spec
    known = ", ".join(spec.name for spec in NODES)
    raise UnknownNodeError(f"unknown node '{name}' (known: {known})")
