"""position_controller in-process: services, commands, the latched phase, the stale-odometry
failsafe through ROS, bad inputs, timing on /diagnostics."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Joy
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.common.measurements import StateEstimate
from uav_corridor.control.controller import TickReason
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import joy_to_command
from uav_corridor.ros.conversions.odometry import estimate_to_odometry
from uav_corridor.ros.conversions.stamps import s_to_stamp
from uav_corridor.ros.position_controller import PositionControllerNode, resolve_vehicle
from uav_corridor.ros.testing import node_parameters

#: sim-time step of the harness: one 200 Hz controller period
DT = 0.005


class Harness:
    """The controller on sim time that only the test advances (`/clock`), one step of DT
    at a time and only once the controller has taken the previous one: a loaded machine
    slows the test down but never ages the odometry on the controller's clock. Odometry
    (stamped with the step's time) goes with every step unless told otherwise."""

    def __init__(self, ros_context: Any, executor: Any, spin_until: Any,
                 sim_time: bool = True, **overrides: Any) -> None:
        params = node_parameters("position_controller", **overrides)
        if sim_time:
            params.append(Parameter("use_sim_time", Parameter.Type.BOOL, True))
        self.ctrl = PositionControllerNode(context=ros_context, parameter_overrides=params)
        self.node = Node("test_mission", context=ros_context)
        executor.add_node(self.ctrl)
        executor.add_node(self.node)
        self.spin_until = spin_until
        self.sim_time = sim_time
        self.t = 100.0
        self.commands: list[Joy] = []
        self.phases: list[str] = []
        self.node.create_subscription(Joy, topics.COMMAND, self.commands.append, qos.COMMAND)
        self.node.create_subscription(String, topics.CONTROLLER_PHASE,
                                      lambda m: self.phases.append(m.data),
                                      qos.PHASES)
        self.clock = self.node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.odom = self.node.create_publisher(Odometry, topics.ODOMETRY, qos.STATE)
        self.goal = self.node.create_publisher(PoseStamped, topics.GOAL, qos.STATE)
        self.path = self.node.create_publisher(Path, topics.PATH, qos.STATE)
        if sim_time:
            self.clock.publish(Clock(clock=s_to_stamp(self.t)))

    def now_s(self) -> float:
        return self.ctrl.get_clock().now().nanoseconds * 1e-9

    def publish_odometry(self, z: float = 0.0, bad: bool = False) -> None:
        stamp = self.t if self.sim_time else self.now_s()
        est = StateEstimate(stamp, np.array([0.0, 0.0, np.nan if bad else z]),
                            np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.eye(3) * 1e-6,
                            np.eye(3) * 1e-4)
        self.odom.publish(estimate_to_odometry(est, "world", "base_link"))

    def step(self, odometry: bool, z: float) -> None:
        """Advance sim time by DT once the controller's clock has reached the last step."""
        if self.now_s() < self.t - 1e-6:
            return
        self.t = round(self.t + DT, 6)
        self.clock.publish(Clock(clock=s_to_stamp(self.t)))
        if odometry:
            self.publish_odometry(z)

    def spin(self, predicate: Any, timeout_s: float = 30.0, odometry: bool = True,
             z: float = 0.0) -> bool:
        """Step sim time until `predicate()` (`timeout_s` of wall time: generous)."""
        def step() -> bool:
            self.step(odometry, z)
            return predicate()
        return self.spin_until(step, timeout_s)

    def spin_with_odometry(self, predicate: Any, timeout_s: float = 30.0, z: float = 0.0
                           ) -> bool:
        return self.spin(predicate, timeout_s, True, z)

    def call(self, srv_type: Any, name: str, request: Any) -> Any:
        """A service call, made once the controller has fresh odometry."""
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=10.0)
        assert self.spin_with_odometry(lambda: self.ctrl.core.odometry_fresh(self.now_s()))
        future = client.call_async(request)
        assert self.spin_with_odometry(future.done)
        return future.result()


@pytest.fixture
def h(ros_context: Any, executor: Any, spin_until: Any) -> Harness:
    return Harness(ros_context, executor, spin_until, mission__arm_settle_s=1.0)


def ticks(h: Harness) -> int:
    return len(h.ctrl.diagnostics.health.windows.get("compute_ms", ()))


def test_arm_takeoff_commands_and_phase(h: Harness) -> None:
    assert h.spin(lambda: h.phases == ["starting"], odometry=False)  # latched initial phase
    assert h.spin(lambda: ticks(h) >= 20, odometry=False)
    assert not h.commands  # nothing is commanded before fresh odometry (finding R10)
    assert h.spin_with_odometry(lambda: h.phases == ["starting", "disarmed"])
    assert h.spin_with_odometry(lambda: len(h.commands) > 5)
    assert not joy_to_command(h.commands[-1]).armed
    refused = h.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
    assert not refused.success and "arm first" in refused.message
    assert h.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True)).success
    reply = h.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
    assert reply.success and "taking off" in reply.message
    assert h.spin_with_odometry(lambda: h.phases[-1:] == ["takeoff"])
    h.commands.clear()
    assert h.spin_with_odometry(lambda: len(h.commands) > 2)
    idle = joy_to_command(h.commands[0])
    assert idle.armed and idle.thrust == 0.0  # arm_settle_s at low throttle first
    assert h.spin_with_odometry(lambda: joy_to_command(h.commands[-1]).thrust > 0.3)
    cmd = joy_to_command(h.commands[-1])
    assert cmd.armed  # climbing: more than the hover thrust (0.41) is pushed
    assert abs(cmd.roll_rad) < 1e-6 and abs(cmd.pitch_rad) < 1e-6
    # the command's stamp is the odometry stamp it was computed from (not later than now)
    assert h.commands[-1].header.stamp.sec <= int(h.now_s()) + 1


def test_stale_odometry_failsafe_through_ros(h: Harness) -> None:
    h.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True))
    h.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
    assert h.spin_with_odometry(lambda: h.phases[-1:] == ["takeoff"])
    # odometry stops: failsafe once it is older than the 100 ms timeout (of sim time)
    t_stop = h.t
    assert h.spin(lambda: h.phases[-1:] == ["failsafe"], odometry=False)
    # (the stale check starts with the climb, after arm_settle_s at idle on the ground)
    expected = max(t_stop + 0.1, h.ctrl.core.takeoff_guard.start_s)
    assert h.ctrl.core.failsafe_start_s == pytest.approx(expected, abs=2 * DT)
    h.commands.clear()
    assert h.spin(lambda: len(h.commands) > 5, odometry=False)
    cmd = joy_to_command(h.commands[-1])
    assert cmd.armed and cmd.roll_rad == cmd.pitch_rad == cmd.yaw_rate_rad_s == 0.0
    assert cmd.thrust == pytest.approx(h.ctrl.core.hover_thrust, abs=0.05)
    report = h.ctrl.diagnostics.report()
    assert report.level == 1 and "failsafe" in report.message
    # odometry back (the vehicle in the air): the interrupted takeoff carries on (a dropout
    # shorter than hold_s) or it hovers there
    assert h.spin_with_odometry(lambda: h.phases[-1:] in (["takeoff"], ["hover"]), z=0.5)


def test_a_takeoff_that_stays_on_the_floor_is_aborted_and_counted(h: Harness) -> None:
    h.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True))
    h.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
    assert h.spin_with_odometry(lambda: h.phases[-1:] == ["takeoff"])
    # the odometry stays on the floor: arm_settle_s 1 s + takeoff_check_s 2 s, then disarmed
    assert h.spin_with_odometry(lambda: h.phases[-1:] == ["disarmed"])
    assert h.spin_with_odometry(lambda: not joy_to_command(h.commands[-1]).armed)
    assert h.ctrl.diagnostics.health.counters["takeoff aborts"] == 1
    assert h.ctrl.core.takeoff_aborts == 1


def test_bad_inputs_are_counted_not_fatal(h: Harness) -> None:
    h.publish_odometry(bad=True)
    goal = PoseStamped()
    goal.pose.position.x = 1.0
    h.goal.publish(goal)  # not airborne: refused
    h.path.publish(Path())  # empty: bad input
    assert h.spin(lambda: h.ctrl.diagnostics.health.counters["bad path"] == 1,
                  odometry=False)
    assert h.ctrl.diagnostics.health.counters["bad odometry"] == 1
    assert h.ctrl.core.phase.value == "starting"  # bad odometry is no odometry


def test_timing_on_diagnostics(ros_context: Any, executor: Any, spin_until: Any) -> None:
    h = Harness(ros_context, executor, spin_until, sim_time=False)  # the wall clock's rate
    end = time.monotonic() + 1.0
    h.spin_until(lambda: time.monotonic() > end, 3.0)
    values = h.ctrl.diagnostics.report().values
    for key in ("tick rate (Hz)", "compute_ms p50", "compute_ms p99", "period_jitter_ms p99"):
        assert key in values
    assert float(values["tick rate (Hz)"]) > 20.0  # loaded test machine; bench has figures
    assert float(values["compute_ms p50"]) < 5.0


def test_platform_preset_sets_mass_and_thrust(ros_context: Any) -> None:
    from uav_corridor.common.platform import load_platform
    from uav_corridor.ros.position_controller import PositionControllerConfig

    cfg = resolve_vehicle(PositionControllerConfig(platform="micro_hexa"))
    preset = load_platform("micro_hexa")
    assert cfg.vehicle.mass_kg == preset.mass_kg
    assert cfg.vehicle.max_thrust_n == pytest.approx(preset.max_thrust_n)


def test_a_restart_in_the_air_hovers_there_and_reports_it(h: Harness) -> None:
    assert h.spin_with_odometry(lambda: h.phases[-1:] == ["hover"], z=1.2)
    assert h.phases == ["starting", "hover"]
    assert h.spin_with_odometry(lambda: len(h.commands) > 5, z=1.2)
    assert all(joy_to_command(c).armed for c in h.commands)  # never a disarm in the air
    assert h.ctrl.diagnostics.health.counters["resumed in flight"] == 1
    assert h.ctrl.diagnostics.report().values["reason"] == TickReason.FLYING.value


def test_the_climb_waits_for_the_vehicle_to_report_armed(h: Harness) -> None:
    arming = h.node.create_publisher(String, topics.VEHICLE_ARMING, qos.LATCHED)
    arming.publish(String(data="disarmed"))  # a link that reports the vehicle's arming
    assert h.spin_with_odometry(lambda: h.ctrl.core.takeoff_guard.vehicle_reports)
    h.call(SetBool, topics.SRV_ARM, SetBool.Request(data=True))
    h.call(Trigger, topics.SRV_TAKEOFF, Trigger.Request())
    waiting = TickReason.WAITING_FOR_ARMED
    assert h.spin_with_odometry(lambda: h.ctrl.core.last_reason is waiting)
    waited_from = h.t
    assert h.spin_with_odometry(lambda: h.t > waited_from + 1.5)  # past arm_settle_s
    assert joy_to_command(h.commands[-1]).thrust == 0.0  # at idle: not confirmed yet
    arming.publish(String(data="armed"))
    assert h.spin_with_odometry(lambda: joy_to_command(h.commands[-1]).thrust > 0.3)
    arming.publish(String(data="not a state"))
    assert h.spin_with_odometry(
        lambda: h.ctrl.diagnostics.health.counters["bad vehicle arming"] == 1)
