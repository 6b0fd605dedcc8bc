"""Repeated corridor passes (`plan.repeat_until_s`, the endurance soak): back along the
flown track, hover, the corridor again, until the time is up; then land."""

from __future__ import annotations

import itertools
import math

from uav_corridor.mission.sequencer import (
    RETRACE_SPACING_M,
    MissionPhase,
    MissionPlan,
    MissionSequencer,
)

PLAN = MissionPlan(hover_start_s=1.0, hover_end_s=1.0, step_timeout_s=60.0,
                   max_request_attempts=3, retry_interval_s=0.5, repeat_until_s=25.0)
START = (0.0, 0.0, 1.25)


class Vehicle:
    """A scripted controller: flies the corridor x 0 -> 6 m in 6 s and waypoints back in
    3 s; answers requests as the position controller does."""

    def __init__(self) -> None:
        self.phase, self.position = "disarmed", (0.0, 0.0, 0.0)
        self.calls: list[str] = []
        self.paths: list[tuple[tuple[float, float, float], ...]] = []
        self._until = math.inf
        self._drop_next_path = False

    def request(self, seq: MissionSequencer, request: object, t: float) -> None:
        service = request.service  # type: ignore[attr-defined]
        self.calls.append(service)
        if service == "return":
            self.paths.append(request.waypoints)  # type: ignore[attr-defined]
            if not self._drop_next_path:
                self.phase, self._until = "waypoints", t + 3.0
            self._drop_next_path = False
        else:
            self.phase = {"arm": "idle", "takeoff": "takeoff", "follow_corridor": "corridor",
                          "land": "landing"}[service]
            self._until = t + {"arm": math.inf, "takeoff": 2.0, "follow_corridor": 6.0,
                               "land": 2.0}[service]
        seq.on_reply(request, True, "ok", t)  # type: ignore[arg-type]

    def step(self, t: float) -> None:
        if self.phase == "corridor":
            self.position = (6.0 - (self._until - t), 0.0, 1.25)
        elif self.phase == "waypoints":
            self.position = (6.0 * (self._until - t) / 3.0, 0.0, 1.25)
        elif self.phase == "takeoff":
            self.position = START
        if t >= self._until:
            self.phase = "disarmed" if self.phase == "landing" else "hover"
            self._until = math.inf


def fly(seq: MissionSequencer, vehicle: Vehicle, until_s: float = 120.0) -> None:
    t = 0.0
    while t < until_s and not seq.phase.finished:
        vehicle.step(t)
        request = seq.update(t, vehicle.phase, True, vehicle.position)
        if request is not None:
            vehicle.request(seq, request, t)
        t = round(t + 0.05, 6)


def test_passes_repeat_until_the_time_is_up_then_it_lands() -> None:
    seq, vehicle = MissionSequencer(PLAN), Vehicle()
    fly(seq, vehicle)
    assert seq.phase is MissionPhase.DONE
    corridors = vehicle.calls.count("follow_corridor")
    assert corridors == seq.passes + 1 >= 2
    assert vehicle.calls[-1] == "land" and vehicle.calls.count("return") == seq.passes
    path = vehicle.paths[0]
    assert path[-1] == START  # home: where the first hover was
    xs = [p[0] for p in path]
    assert xs == sorted(xs, reverse=True) and xs[0] > 5.0  # the track, retraced from its end
    assert all(math.dist(a, b) >= RETRACE_SPACING_M - 1e-9
               for a, b in itertools.pairwise(path[:-1]))


def test_one_pass_without_repeat_until() -> None:
    seq, vehicle = MissionSequencer(MissionPlan(hover_start_s=1.0, hover_end_s=1.0)), Vehicle()
    fly(seq, vehicle)
    assert seq.phase is MissionPhase.DONE and seq.passes == 0
    assert vehicle.calls == ["arm", "takeoff", "follow_corridor", "land"]


def test_a_lost_path_is_sent_again_and_too_many_losses_fail_the_mission() -> None:
    seq, vehicle = MissionSequencer(PLAN), Vehicle()
    vehicle._drop_next_path = True  # the first way back never reaches the controller
    fly(seq, vehicle, until_s=40.0)
    first = vehicle.calls.index("return")
    assert vehicle.calls[first + 1] == "return"  # asked again after 3 x retry_interval_s
    assert seq.passes >= 1

    seq, vehicle = MissionSequencer(PLAN), Vehicle()
    original = vehicle.request

    def never_flies(s: MissionSequencer, request: object, t: float) -> None:
        vehicle._drop_next_path = True
        original(s, request, t)

    vehicle.request = never_flies  # type: ignore[method-assign]
    fly(seq, vehicle, until_s=60.0)
    assert seq.phase is MissionPhase.FAILED and "way back" in seq.reason
    assert vehicle.calls.count("return") == PLAN.max_request_attempts


def test_the_mission_node_publishes_the_way_back_as_a_path(ros_context: object,
                                                           executor: object,
                                                           spin_until: object) -> None:
    from nav_msgs.msg import Path

    from uav_corridor.mission.sequencer import Request
    from uav_corridor.ros import qos, topics
    from uav_corridor.ros.mission_node import MissionNode
    from uav_corridor.ros.testing import node_parameters

    node = MissionNode(context=ros_context, parameter_overrides=node_parameters(
        "mission_node", plan__repeat_until_s=60.0))
    executor.add_node(node)  # type: ignore[attr-defined]
    paths: list[Path] = []
    node.create_subscription(Path, topics.PATH, paths.append, qos.STATE)
    way_back = ((6.0, 0.0, 1.25), (3.0, 0.0, 1.25), START)
    node._call(Request("return", way_back))
    assert spin_until(lambda: paths, 5.0)  # type: ignore[operator]
    points = [(p.pose.position.x, p.pose.position.y, p.pose.position.z)
              for p in paths[0].poses]
    assert points == list(way_back) and paths[0].header.frame_id == "world"
    assert node.core.phase is MissionPhase.RETURN


def test_the_mission_node_sees_every_controller_phase_change(ros_context: object,
                                                             executor: object,
                                                             spin_until: object) -> None:
    """A restart's "starting" and the "hover" right after it are published back to back:
    the mission node's subscription must hand both to the sequencer (finding R10)."""
    from rclpy.node import Node
    from std_msgs.msg import String

    from uav_corridor.ros import qos, topics
    from uav_corridor.ros.mission_node import MissionNode
    from uav_corridor.ros.testing import node_parameters

    node = MissionNode(context=ros_context, parameter_overrides=node_parameters("mission_node"))
    controller = Node("fake_controller", context=ros_context)  # type: ignore[arg-type]
    for n in (node, controller):
        executor.add_node(n)  # type: ignore[attr-defined]
    phases = controller.create_publisher(String, topics.CONTROLLER_PHASE, qos.LATCHED)
    phases.publish(String(data="hover"))
    assert spin_until(lambda: node._controller_phase == "hover", 5.0)  # type: ignore[operator]
    for text in ("failsafe", "starting", "hover"):
        phases.publish(String(data=text))
    assert spin_until(lambda: node.core.controller_restarts == 1, 5.0)  # type: ignore[operator]
    assert node.core.failsafes == 1
