"""radio_bridge: /cmd/attitude_thrust -> the radio link (DSM2 frames or MAVLink).

DSM2: one 16-byte frame per frame period (22 ms for 1024, 11 ms for 2048) to
`dsm2_host:dsm2_port` over UDP, or to `dsm2_serial` (115200 8N1) for a real transmitter
module. MAVLink (pymavlink, MAVLink 2) to `mavlink_url`: HEARTBEAT at `heartbeat_rate_hz`,
SET_ATTITUDE_TARGET or MANUAL_CONTROL for every command, COMMAND_LONG ARM_DISARM when the
arm state changes (repeated until the vehicle's HEARTBEAT agrees); the vehicle's HEARTBEAT
and ATTITUDE are read back in a thread and reported with the link state on /diagnostics.
Before the first command and whenever commands stop for `limits.command_timeout_s`, failsafe
values go out instead (`uav_corridor.control.radio`).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import Joy

from uav_corridor.common.command import NonFiniteCommandError
from uav_corridor.control.link import LinkError, open_link
from uav_corridor.control.radio import DsmEncoder, RadioCore, RadioLimits, RadioOutput
from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS, DsmFormat
from uav_corridor.protocols.mavlink import MESSAGE_KINDS, GroundStation, summarise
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
    sticks: StickMapping = field(default_factory=StickMapping)
    limits: RadioLimits = field(default_factory=RadioLimits)


class RadioBridge(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("radio_bridge", **node_kwargs)
        self.config = c = declare_config(self, RadioBridgeConfig)
        self.core = RadioCore(c.sticks, c.limits, c.channel_count)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._failsafe: bool | None = None
        self._reason = "starting"
        self.frames_sent = 0
        self.t0_s = time.monotonic()
        if c.protocol == "dsm2":
            url = f"serial:{c.dsm2_serial}:115200" if c.dsm2_serial else \
                f"udpout:{c.dsm2_host}:{c.dsm2_port}"
            self.encoder = DsmEncoder(DsmFormat.from_name(c.dsm2_format),
                                      FIRMWARE_MAPPINGS[c.firmware])
            self.link = self._open(url)
            self.station = None
            self.create_timer(self.encoder.fmt.period_s, self._send_dsm)
        else:
            self.link = self._open(c.mavlink_url)
            self._datagrams = not c.mavlink_url.startswith("serial:")
            self.station = GroundStation(self.link, c.target_system, c.target_component,
                                         heartbeat_timeout_s=c.heartbeat_timeout_s)
            self._last_setpoint_s = float("-inf")
            self._sent_arm: bool | None = None
            self._last_arm_send_s = float("-inf")
            self.create_timer(1.0 / c.heartbeat_rate_hz, self._send_heartbeat)
            self.create_timer(1.0 / c.mavlink_failsafe_rate_hz, self._mavlink_failsafe_tick)
            self._reader = threading.Thread(target=self._read_loop, name="mavlink-reader",
                                            daemon=True)
            self._reader.start()
        self.create_subscription(Joy, topics.COMMAND, self._on_command, qos.COMMAND)
        self.get_logger().info(f"{c.protocol} radio bridge up; failsafe frames until the "
                               f"first command")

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
        if self.station is not None and \
                now - self._last_setpoint_s >= 1.0 / self.config.mavlink_max_rate_hz:
            self._send_mavlink(self.core.output(now))

    # --- DSM2 --------------------------------------------------------------------------------
    def _send_dsm(self) -> None:
        out = self.core.output(self.now_s())
        self.link.write(self.encoder.next_frame(out.channels_us))
        self._sent(out)

    # --- MAVLink -----------------------------------------------------------------------------
    def _send_heartbeat(self) -> None:
        with self._lock:
            self.station.send_heartbeat()  # type: ignore[union-attr]

    def _mavlink_failsafe_tick(self) -> None:
        now = self.now_s()
        if self.core.silent_s(now) > self.config.limits.command_timeout_s:
            self._send_mavlink(self.core.output(now))

    def _send_mavlink(self, out: RadioOutput) -> None:
        c, station = self.config, self.station
        assert station is not None
        with self._lock:
            armed = out.command.armed
            vehicle = station.vehicle
            disagrees = vehicle is not None and vehicle.armed != armed
            if armed != self._sent_arm or (disagrees and out.stamp_s
                                           - self._last_arm_send_s >= 1.0):
                station.send_arm(armed)
                self._sent_arm, self._last_arm_send_s = armed, out.stamp_s
            if c.mavlink_message == "set_attitude_target":
                ms = int((time.monotonic() - self.t0_s) * 1e3)
                station.send_attitude_target(out.command, ms)
            else:
                station.send_manual_control(out.command, c.sticks.max_tilt_rad,
                                            c.sticks.max_yaw_rate_rad_s)
        self._last_setpoint_s = out.stamp_s
        self._sent(out)

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.link.read(0.2)
            except OSError:
                break
            if data:
                with self._lock:
                    self.station.receive(data, self.now_s(),  # type: ignore[union-attr]
                                         datagram=self._datagrams)

    # --- bookkeeping -------------------------------------------------------------------------
    def _sent(self, out: RadioOutput) -> None:
        self.frames_sent += 1
        health = self.diagnostics.health
        health.tick("frames", out.stamp_s)
        if out.failsafe:
            health.count("failsafe frames")
        if out.failsafe != self._failsafe:
            if out.failsafe:
                self.get_logger().warn(f"sending failsafe frames: {out.reason}")
            else:
                self.get_logger().info("commands flowing: sending commanded frames")
            self._failsafe = out.failsafe
        self._reason = out.reason

    @property
    def failsafe(self) -> bool:
        return bool(self._failsafe)

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        extra = {"protocol": self.config.protocol, "frames_sent": str(self.frames_sent),
                 "output": self._reason}
        if self.station is not None:
            with self._lock:
                extra.update(summarise(self.station, now_s))
        if self._failsafe:
            return Level.WARN, f"failsafe: {self._reason}", extra
        if self.station is not None and extra.get("link") != "connected":
            return Level.WARN, f"vehicle link {extra.get('link')}", extra
        return Level.OK, "sending commands", extra

    def destroy_node(self) -> None:
        self._stop.set()
        if self.station is not None and self._reader.is_alive():
            self._reader.join(timeout=1.0)
        self.link.close()
        super().destroy_node()


CONFIG = RadioBridgeConfig
NODE = RadioBridge


def main(args: list[str] | None = None) -> int:
    return run_node(RadioBridge, args)
