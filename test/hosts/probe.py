"""Observer run inside one test host (`ip netns exec NS python probe.py OUT SECONDS [fly]`).

Counts messages on the topics the across-hosts test checks and keeps the newest
/diagnostics status of every node, then writes them as JSON to OUT (twice a second and at
the end), so the test can read what this host's DDS saw. Runs for SECONDS or until SIGINT.
With `fly` it also flies the vehicle through position_controller's services: arm, take off,
hover HOVER_S of sim time, land; the ground truth during the hover and the phases go to OUT.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from sensor_msgs.msg import Image, Joy
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import command_to_joy

WATCHED = ((PoseStamped, topics.mocap_pose("uav"), qos.MOCAP),
           (Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA),
           (Odometry, topics.SIM_GROUND_TRUTH, qos.STATE),
           (Odometry, topics.ODOMETRY, qos.STATE))


HOVER_S = 4.0


class Flight:
    """arm -> takeoff -> hover HOVER_S -> land, driven by the phase and the ground truth."""

    def __init__(self, node: Any) -> None:
        self.node, self.step, self.phases = node, "wait odometry", []
        self.hover: list[list[float]] = []
        self.truth_t = 0.0
        self._future: Any = None
        self._hover_from: float | None = None
        self.clients = {"arm": node.create_client(SetBool, topics.SRV_ARM),
                        "takeoff": node.create_client(Trigger, topics.SRV_TAKEOFF),
                        "land": node.create_client(Trigger, topics.SRV_LAND)}
        node.create_subscription(String, topics.CONTROLLER_PHASE,
                                 lambda m: self.phases.append([self.truth_t, m.data]),
                                 qos.LATCHED)

    def on_truth(self, t: float, p: list[float]) -> None:
        self.truth_t = t
        if self._hover_from is not None and t >= self._hover_from:
            self.hover.append([t, *p])

    def _call(self, name: str, request: Any) -> bool:
        """Start a call once; True when it has completed successfully."""
        if self._future is None:
            if not self.clients[name].service_is_ready():
                return False
            self._future = self.clients[name].call_async(request)
        if not self._future.done():
            return False
        ok = bool(self._future.result().success)
        self._future = None
        return ok

    def advance(self, odometry_count: int) -> None:
        phase = self.phases[-1][1] if self.phases else ""
        if self.step == "wait odometry" and odometry_count > 50:
            self.step = "arm"
        elif self.step == "arm" and self._call("arm", SetBool.Request(data=True)):
            self.step = "takeoff"
        elif self.step == "takeoff" and self._call("takeoff", Trigger.Request()):
            self.step = "climb"
        elif self.step == "climb" and phase == "hover":
            self._hover_from = self.truth_t + 1.0  # settle after the climb
            self.step = "hover"
        elif self.step == "hover" and self.truth_t >= (self._hover_from or 0.0) + HOVER_S:
            self._hover_from = None
            self.step = "land"
        elif self.step == "land" and self._call("land", Trigger.Request()):
            self.step = "landing"
        elif self.step == "landing" and phase == "disarmed":
            self.step = "done"

    def report(self) -> dict[str, Any]:
        return {"step": self.step, "phases": self.phases, "hover": self.hover}


def main(out: Path, seconds: float, fly: bool = False) -> int:
    rclpy.init()
    node = rclpy.create_node("hosts_probe")
    counts = {topic: 0 for _, topic, _ in WATCHED}
    last: dict[str, dict] = {}
    diagnostics: dict[str, dict] = {}

    flight = Flight(node) if fly else None
    # without a controller, a disarmed command: a radio bridge sends nothing until it has one
    commands = None if fly else node.create_publisher(Joy, topics.COMMAND, qos.COMMAND)

    def count(topic: str) -> Any:
        def callback(msg: object) -> None:
            counts[topic] += 1
            if isinstance(msg, Odometry):
                p = msg.pose.pose.position
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                last[topic] = {"x": p.x, "y": p.y, "z": p.z, "t": t}
                if flight is not None and topic == topics.SIM_GROUND_TRUTH:
                    flight.on_truth(t, [p.x, p.y, p.z])
        return callback

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            diagnostics[status.name] = {"level": status.level[0], "message": status.message,
                                        **{kv.key: kv.value for kv in status.values}}

    for msg_type, topic, profile in WATCHED:
        node.create_subscription(msg_type, topic, count(topic), profile)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, qos.STATE)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())

    def dump() -> None:
        tmp = out.with_suffix(".tmp")
        tmp.write_text(json.dumps({"counts": counts, "last": last, "diagnostics": diagnostics,
                                   "flight": flight.report() if flight else None}))
        tmp.replace(out)

    deadline, next_dump = time.monotonic() + seconds, 0.0
    try:
        while rclpy.ok() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
            if commands is not None:
                commands.publish(command_to_joy(AttitudeThrustCommand.disarmed()))
            if flight is not None:
                flight.advance(counts[topics.ODOMETRY])
            if time.monotonic() >= next_dump:
                dump()
                next_dump = time.monotonic() + 0.5
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    dump()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]), float(sys.argv[2]), sys.argv[3:] == ["fly"]))
