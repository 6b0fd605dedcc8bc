"""Closed loop in one process: sim_node (PyBullet vehicle, Vicon out, DSM2/MAVLink in) ->
mocap_bridge -> velocity_observer -> position_controller -> radio_bridge -> sim_node, all on
sim time. Takeoff, 10 s hover (position RMS from ground truth), a 3-waypoint path."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.ros import qos, topics
from uav_corridor.ros.testing import node_parameters, spin_until
from uav_corridor.util.net import free_tcp_port, free_udp_port

pytestmark = pytest.mark.slow

HOVER = (0.0, 0.0, 1.0)
#: Simulated seconds per wall second. The whole graph shares one process (and the GIL) on a
#: loaded 2-core machine; at 0.5 every node keeps its nominal rate in sim time (200 Hz ticks,
#: 100 Hz odometry). At 1.0 here the ticks fall to 50-100 Hz and odometry gaps trip the
#: 100 ms stale-odometry failsafe: the separate processes of a real deployment do not share
#: one interpreter.
RTF = 0.5
#: Stale-odometry and silent-command thresholds in this test: scheduling stalls of the shared
#: process reach 100 ms; the failsafes themselves are exercised in test_position_controller,
#: test_controller, test_radio and test_radio_bridge.
STALE_S = 0.4


WAYPOINTS = [(0.8, 0.0, 1.0), (0.8, 0.8, 1.4), (0.0, 0.4, 1.2)]


class Loop:
    def __init__(self, ros_context: Any, platform: str, protocol: str, law: str = "pid"
                 ) -> None:
        from uav_corridor.ros.mocap_bridge import MocapBridge
        from uav_corridor.ros.position_controller import PositionControllerNode
        from uav_corridor.ros.radio_bridge import RadioBridge
        from uav_corridor.ros.sim_node import SimNode
        from uav_corridor.ros.velocity_observer import VelocityObserver

        vicon, dsm2, mav = free_udp_port(), free_udp_port(), free_udp_port()
        sim_time = Parameter("use_sim_time", value=True)

        def params(name: str, **kw: Any) -> list[Parameter]:
            return [*node_parameters(name, **kw), sim_time]

        self.nodes = [
            SimNode(context=ros_context, parameter_overrides=params(
                "sim_node", platform=platform, real_time_factor=RTF, vicon__port=vicon,
                radio__dsm2_port=dsm2, radio__mavlink_port=mav, camera__enabled=False,
                camera__video_port=free_tcp_port())),
            MocapBridge(context=ros_context, parameter_overrides=params("mocap_bridge",
                                                                        port=vicon)),
            VelocityObserver(context=ros_context, parameter_overrides=params(
                "velocity_observer")),
            PositionControllerNode(context=ros_context, parameter_overrides=params(
                "position_controller", platform=platform, law=law,
                failsafe__odometry_timeout_s=STALE_S)),
            RadioBridge(context=ros_context, parameter_overrides=params(
                "radio_bridge", protocol=protocol, dsm2_port=dsm2,
                limits__command_timeout_s=STALE_S,
                mavlink_url=f"udpout:127.0.0.1:{mav}")),
        ]
        self.ctrl = self.nodes[3]
        self.probe = Node("test_probe", context=ros_context,
                          parameter_overrides=[sim_time])
        self.truth: list[tuple[float, np.ndarray]] = []
        self.probe.create_subscription(Odometry, topics.SIM_GROUND_TRUTH, self._on_truth,
                                       qos.STATE)
        self.path_pub = self.probe.create_publisher(Path, topics.PATH, qos.STATE)
        self.phases: list[tuple[float, str]] = []
        self.probe.create_subscription(String, topics.CONTROLLER_PHASE,
                                       lambda m: self.phases.append((self.sim_time(), m.data)),
                                       qos.LATCHED)
        self.executor = SingleThreadedExecutor(context=ros_context)
        for node in [*self.nodes, self.probe]:
            self.executor.add_node(node)

    def _on_truth(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.truth.append((t, np.array([p.x, p.y, p.z])))

    def sim_time(self) -> float:
        return self.truth[-1][0] if self.truth else 0.0

    def spin(self, predicate: Any, timeout_s: float) -> bool:
        return spin_until(self.executor, predicate, timeout_s)

    def wait_sim(self, duration_s: float, timeout_s: float = 120.0) -> None:
        end = self.sim_time() + duration_s
        assert self.spin(lambda: self.sim_time() >= end, timeout_s)

    def call(self, srv: Any, name: str, request: Any) -> Any:
        client = self.probe.create_client(srv, name)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(request)
        assert self.spin(future.done, 20.0)
        return future.result()

    def describe(self) -> str:
        """Phases, the last ground-truth position and every node's diagnostics (on failure)."""
        lines = [f"phases {self.phases[:40]}",
                 f"last truth {self.truth[-1] if self.truth else None}",
                 "(a sim 'real-time factor' well below 0.5 means this machine was too loaded "
                 "for the whole graph in one process)"]
        lines += [f"{n.get_name()}: {n.diagnostics.report().values}" for n in self.nodes]
        lines.append("truth every 0.2 s: " + " ".join(
            f"{t:.1f}:{p[0]:.2f},{p[1]:.2f},{p[2]:.2f}" for t, p in self.truth[::20]))
        return "\n".join(lines)

    def close(self) -> None:
        for node in [*self.nodes, self.probe]:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()


# Both presets and both protocols; the other two pairings pass too (docs/control.md) but
# cost another 90 s of this area's test time.
@pytest.mark.parametrize(("platform", "protocol"), [
    ("micro_quad", "dsm2"), ("micro_hexa", "mavlink"),
])
def test_takeoff_hover_and_waypoints(ros_context: Any, platform: str, protocol: str) -> None:
    loop = Loop(ros_context, platform, protocol)
    try:
        assert loop.spin(lambda: loop.sim_time() > 0.5
                         and loop.ctrl.core.odometry_fresh(loop.ctrl.now_s()), 30.0)
        reply = loop.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True))
        assert reply.success, reply.message
        assert loop.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request()).success
        assert loop.spin(lambda: loop.ctrl.core.phase.value == "hover", 60.0)
        loop.wait_sim(1.0)  # settle after the climb
        t0 = loop.sim_time()
        loop.wait_sim(10.0)
        start = loop.truth[0][1]
        target = np.array([start[0], start[1], HOVER[2]])
        hover = np.array([p for t, p in loop.truth if t >= t0])
        rms = math.sqrt(np.mean(np.sum((hover - target) ** 2, axis=1)))
        print(f"{platform}/{protocol}: hover RMS {rms * 100:.2f} cm over 10 s; phases "
              f"{loop.phases}")
        assert rms <= 0.03, loop.describe()
        path = Path()
        path.header.frame_id = "world"
        for w in WAYPOINTS:
            pose = PoseStamped()
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = w
            path.poses.append(pose)
        loop.path_pub.publish(path)
        assert loop.spin(lambda: loop.ctrl.core.phase.value == "waypoints", 20.0)
        assert loop.spin(lambda: loop.ctrl.core.phase.value == "hover", 120.0), loop.describe()
        loop.wait_sim(2.0)
        visited = {i for i, w in enumerate(WAYPOINTS)
                   for _, p in loop.truth if np.linalg.norm(p - w) < 0.1}
        assert visited == {0, 1, 2}, loop.describe()
        assert np.linalg.norm(loop.truth[-1][1] - WAYPOINTS[-1]) < 0.08, loop.describe()
    finally:
        loop.close()
