"""radio_bridge: /cmd/attitude_thrust -> the radio link (DSM2 frames or MAVLink).

DSM2: one 16-byte frame per frame period (22 ms for 1024, 11 ms for 2048) to
`dsm2_host:dsm2_port` (UDP) or `dsm2_serial` (115200 8N1, a transmitter module). MAVLink
(pymavlink, MAVLink 2) to `mavlink_url`: HEARTBEATs, a setpoint per command, ARM_DISARM with
COMMAND_ACK handling until the vehicle's HEARTBEAT agrees (`arming.*`); `vehicle/arming`
(latched) says what the vehicle's arming is. Nothing is sent before the first command (the
vehicle's receiver failsafe covers a restart), failsafe values after `limits.command_timeout_s`
of silence. The policies are in `uav_corridor.control` (radio, arming, mavlink_radio).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import Joy
from std_msgs.msg import String

from uav_corridor.common.command import NonFiniteCommandError
from uav_corridor.control.arming import ArmingConfig, VehicleArming
from uav_corridor.control.link import LinkError, open_link
from uav_corridor.control.mavlink_radio import MavlinkRadio
from uav_corridor.control.radio import (
    DsmEncoder,
    OutputLog,
    RadioCore,
    RadioLimits,
    RadioOutput,
)
from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS, DsmFormat
from uav_corridor.protocols.mavlink import MESSAGE_KINDS
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import joy_to_command
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

DSM_FORMATS = tuple(f.name.lower() for f in DsmFormat)


@dataclass(frozen=True)
class RadioBridgeConfig:
    protocol: str = param("dsm2", "radio protocol", choices=("dsm2", "mavlink"))
    dsm2_host: str = param("127.0.0.1", "UDP destination of the DSM2 frames")
    dsm2_port: int = param(15000, "UDP port of the DSM2 frames", min=1, max=65535)
    dsm2_serial: str = param("", "serial device for a transmitter module (115200 8N1); "
                             "empty = UDP")
    dsm2_format: str = param("dsm2_2048_11ms", "DSM frame format", choices=DSM_FORMATS)
    firmware: str = param("px4", "receiving firmware's count->us mapping",
                          choices=tuple(FIRMWARE_MAPPINGS))
    channel_count: int = param(7, "channels sent (7 fills one frame; 8-12 use frame pairs)",
                               min=5, max=12)
    mavlink_url: str = param("udpout:127.0.0.1:14560", "MAVLink link (udpout:, udpin:, "
                             "serial:DEVICE:BAUD)")
    mavlink_message: str = param("set_attitude_target", "setpoint message",
                                 choices=MESSAGE_KINDS)
    target_system: int = param(1, "vehicle system id (0 = first vehicle heard)", min=0,
                               max=255)
    target_component: int = param(1, "vehicle component id", min=0, max=255)
    heartbeat_rate_hz: float = param(1.0, "GCS HEARTBEAT rate", min=0.1, max=10.0,
                                     unit="Hz")
    heartbeat_timeout_s: float = param(3.0, "vehicle HEARTBEAT silence = link lost",
                                       min=0.5, unit="s")
    mavlink_max_rate_hz: float = param(250.0, "max setpoint message rate", min=1.0,
                                       unit="Hz")
    mavlink_failsafe_rate_hz: float = param(50.0, "setpoint rate while in failsafe",
                                            min=1.0, unit="Hz")
    arming: ArmingConfig = field(default_factory=ArmingConfig)
    sticks: StickMapping = field(default_factory=StickMapping)
    limits: RadioLimits = field(default_factory=RadioLimits)


class RadioBridge(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("radio_bridge", **node_kwargs)
        self.config = c = declare_config(self, RadioBridgeConfig)
        self.core = RadioCore(c.sticks, c.limits, c.channel_count)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self.output_log = OutputLog()
        self._arming_pub = self.create_publisher(String, topics.VEHICLE_ARMING, qos.LATCHED)
        self._arming: VehicleArming | None = None
        self.mavlink: MavlinkRadio | None = None
        if c.protocol == "dsm2":
            url = f"serial:{c.dsm2_serial}:115200" if c.dsm2_serial else \
                f"udpout:{c.dsm2_host}:{c.dsm2_port}"
            self.encoder = DsmEncoder(DsmFormat.from_name(c.dsm2_format),
                                      FIRMWARE_MAPPINGS[c.firmware])
            self.link = self._open(url)
            self.create_timer(self.encoder.fmt.period_s, self._send_dsm)
            self._publish_arming(VehicleArming.NO_FEEDBACK)  # DSM2 tells nothing back
        else:
            self.link = self._open(c.mavlink_url)
            self.mavlink = MavlinkRadio(
                self.link, c.sticks, c.arming, target_system=c.target_system,
                target_component=c.target_component, heartbeat_timeout_s=c.heartbeat_timeout_s,
                message=c.mavlink_message, max_rate_hz=c.mavlink_max_rate_hz,
                datagrams=not c.mavlink_url.startswith("serial:"))
            self.create_timer(1.0 / c.heartbeat_rate_hz, self.mavlink.heartbeat)
            self.create_timer(1.0 / c.mavlink_failsafe_rate_hz, self._mavlink_tick)
            self.mavlink.start_reader(self.now_s)
        self.create_subscription(Joy, topics.COMMAND, self._on_command, qos.COMMAND)
        self.get_logger().info(f"{c.protocol} radio bridge up; nothing is sent until the "
                               "first command (the vehicle's receiver failsafe meanwhile)")

    def _open(self, url: str) -> Any:
        try:
            return open_link(url)
        except LinkError as exc:
            raise ValueError(str(exc)) from None

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- input -------------------------------------------------------------------------------
    def _on_command(self, msg: Joy) -> None:
        now = self.now_s()
        try:
            self.core.accept(joy_to_command(msg), now)
        except (MessageConversionError, NonFiniteCommandError) as exc:
            self.diagnostics.health.count("rejected commands")
            self.get_logger().warn(f"command rejected, not sent: {exc}",
                                   throttle_duration_sec=5.0)
            return
        self.diagnostics.health.tick("commands", now)
        if self.mavlink is not None and self.mavlink.setpoint_due(now):
            self._send_mavlink(self.core.output(now))

    # --- DSM2 --------------------------------------------------------------------------------
    def _send_dsm(self) -> None:
        out = self.core.output(self.now_s())
        if out is None:
            self.diagnostics.health.count("periods without a command")
            return
        self.link.write(self.encoder.next_frame(out.channels_us))
        self._sent(out)

    # --- MAVLink -----------------------------------------------------------------------------
    def _mavlink_tick(self) -> None:
        now = self.now_s()
        report = self.mavlink.arming_update(now)  # type: ignore[union-attr]
        if report is not None:
            self._publish_arming(report)
        if self.core.silent_s(now) > self.config.limits.command_timeout_s:
            self._send_mavlink(self.core.output(now))

    def _send_mavlink(self, out: RadioOutput | None) -> None:
        if out is None:
            self.diagnostics.health.count("periods without a command")
            return
        self.mavlink.send(out)  # type: ignore[union-attr]
        self._sent(out)

    def _publish_arming(self, report: VehicleArming) -> None:
        if report is not self._arming:
            self.get_logger().info(f"vehicle arming: {report.value}")
        self._arming = report
        self._arming_pub.publish(String(data=report.value))

    # --- bookkeeping -------------------------------------------------------------------------
    def _sent(self, out: RadioOutput) -> None:
        self.diagnostics.health.tick("frames", out.stamp_s)
        change = self.output_log.sent(out)
        if change is not None and change[0]:
            self.get_logger().warn(change[1])
        elif change is not None:  # rclpy: one severity per call site
            self.get_logger().info(change[1])

    @property
    def failsafe(self) -> bool:
        """Not sending commanded frames (nothing yet, or the failsafe)."""
        return self.output_log.failsafe is not False

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        link = self.mavlink.summary(now_s) if self.mavlink is not None else None
        level, message, extra = self.output_log.status(self.config.protocol, link)
        extra["failsafe frames count"] = str(self.output_log.failsafe_frames)
        return level, message, extra

    def destroy_node(self) -> None:
        if self.mavlink is not None:
            self.mavlink.stop_reader()
        self.link.close()
        super().destroy_node()


CONFIG = RadioBridgeConfig
NODE = RadioBridge


def main(args: list[str] | None = None) -> int:
    return run_node(RadioBridge, args)
