"""radio_bridge's MAVLink side without ROS: setpoints, HEARTBEATs and the arming handshake
on a link, the vehicle's messages read back.

`MavlinkRadio` is shared by the bridge's executor (setpoints at up to `max_rate_hz`, the
GCS HEARTBEAT) and its reader thread (`receive`), hence the lock. Each setpoint goes with
the arming handshake's decision (`control.arming.ArmingHandshake`): an ARM_DISARM when the
command's arm state changes, and again while the vehicle's HEARTBEAT disagrees; the
vehicle's COMMAND_ACKs of ARM_DISARM feed the handshake. What the vehicle's arming is
(`VehicleArming`) comes from its HEARTBEAT, and is UNKNOWN while the link is not connected.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from uav_corridor.control.arming import ArmingConfig, ArmingHandshake, VehicleArming
from uav_corridor.control.radio import RadioOutput
from uav_corridor.protocols.mavlink import GroundStation, summarise
from uav_corridor.protocols.rc import StickMapping


class MavlinkRadio:
    def __init__(self, link: Any, sticks: StickMapping, arming: ArmingConfig, *,
                 target_system: int = 1, target_component: int = 1,
                 heartbeat_timeout_s: float = 3.0, message: str = "set_attitude_target",
                 max_rate_hz: float = 250.0, datagrams: bool = True) -> None:
        self.link = link  # write(bytes), read(timeout_s) -> bytes, close()
        self.station = GroundStation(link, target_system, target_component,
                                     heartbeat_timeout_s=heartbeat_timeout_s)
        self.handshake = ArmingHandshake(arming)
        self.sticks = sticks
        self.message = message
        self.min_period_s = 1.0 / max_rate_hz
        self.datagrams = datagrams
        self.lock = threading.Lock()
        self._last_setpoint_s = float("-inf")
        self._t0 = time.monotonic()
        self._reported: tuple[VehicleArming, int] | None = None
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    def start_reader(self, now_s: Callable[[], float]) -> None:
        """Read the link in a thread of its own, stamping what arrives with `now_s()`."""
        self._reader = threading.Thread(target=self._read_loop, args=(now_s,),
                                        name="mavlink-reader", daemon=True)
        self._reader.start()

    def _read_loop(self, now_s: Callable[[], float]) -> None:
        while not self._stop.is_set():
            try:
                data = self.link.read(0.2)
            except OSError:
                break
            if data:
                self.receive(data, now_s())

    def stop_reader(self) -> None:
        self._stop.set()
        if self._reader is not None and self._reader.is_alive():
            self._reader.join(timeout=1.0)

    def _vehicle_armed(self, now_s: float) -> bool | None:
        vehicle = self.station.vehicle
        if vehicle is None or self.station.link_state(now_s) != "connected":
            return None
        return vehicle.armed

    def setpoint_due(self, now_s: float) -> bool:
        """A new command may go out now (at most `max_rate_hz`)."""
        return now_s - self._last_setpoint_s >= self.min_period_s

    def heartbeat(self) -> None:
        with self.lock:
            self.station.send_heartbeat()

    def send(self, out: RadioOutput) -> None:
        """One setpoint, preceded by an ARM_DISARM when the handshake says so."""
        with self.lock:
            armed = out.command.armed
            if self.handshake.due(armed, self._vehicle_armed(out.stamp_s), out.stamp_s):
                self.station.send_arm(armed)
            if self.message == "set_attitude_target":
                ms = int((time.monotonic() - self._t0) * 1e3)
                self.station.send_attitude_target(out.command, ms)
            else:
                self.station.send_manual_control(out.command, self.sticks.max_tilt_rad,
                                                 self.sticks.max_yaw_rate_rad_s)
        self._last_setpoint_s = out.stamp_s

    def receive(self, data: bytes, now_s: float) -> None:
        """Bytes from the link (the reader thread)."""
        with self.lock:
            self.station.receive(data, now_s, datagram=self.datagrams)
            for result, t_s in self.station.take_acks(mavlink.MAV_CMD_COMPONENT_ARM_DISARM):
                self.handshake.on_ack(result, t_s)

    def arming(self, now_s: float) -> VehicleArming:
        """What the vehicle's arming is."""
        with self.lock:
            return self.handshake.state(self._vehicle_armed(now_s))

    def arming_update(self, now_s: float) -> VehicleArming | None:
        """The arming to publish now: on every change and with every vehicle HEARTBEAT (its
        evidence: a report received after an arm request then speaks of that request)."""
        with self.lock:
            vehicle = self.station.vehicle
            report = (self.handshake.state(self._vehicle_armed(now_s)),
                      vehicle.heartbeats if vehicle is not None else 0)
        if report == self._reported:
            return None
        self._reported = report
        return report[0]

    def summary(self, now_s: float) -> dict[str, Any]:
        with self.lock:
            return {**summarise(self.station, now_s), **self.handshake.figures(),
                    "vehicle arming": self.handshake.state(self._vehicle_armed(now_s)).value}
