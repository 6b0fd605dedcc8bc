"""The vehicle's MAVLink side (pymavlink): setpoints and arming in, HEARTBEAT/ATTITUDE out.

Accepted (MAVLink 1 or 2, any sender system; target_system 0 or ours):
- SET_ATTITUDE_TARGET: quaternion (w, x, y, z) of the body (FRD) in local NED, as the MAVLink
  standard defines it, and thrust 0..1 (our collective thrust fraction). Converted to the
  project's ZYX roll/pitch of base_link (FLU) in world (ENU). If the yaw-rate bit is not
  ignored, body_yaw_rate (FRD, positive clockwise) becomes the yaw-rate setpoint; otherwise
  the quaternion's heading is held. A target with ATTITUDE_IGNORE is unsupported (counted).
- MANUAL_CONTROL: x = pitch (forward +), y = roll (right +), z = thrust 0..1000, r = yaw
  (clockwise +), scaled by the stick model's max tilt and max yaw rate.
- COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arms, 0 disarms (answered with
  COMMAND_ACK); arming takes effect when the thrust setpoint is low. As PX4 and ArduPilot
  do, a disarm while the vehicle is flying (not landed) is DENIED unless forced
  (param2 = 21196). The first `refuse_arms` arm requests are TEMPORARILY_REJECTED (failing
  pre-arm checks, `fc.refuse_arm_requests`), a test of the ground station's retries.
- HEARTBEAT: remembers the ground station's address (telemetry goes there).
Every datagram is parsed on its own (a datagram carries whole packets), so a truncated one
cannot corrupt the next. Sent back: HEARTBEAT (1 Hz) and ATTITUDE (NED/FRD) to the last
sender of a valid message.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.radio import PeerFilter, RadioCommand

#: NED <-> ENU (swap x/y, negate z) and FRD <-> FLU (negate y, z); each is its own inverse.
ENU_FROM_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])
INT16_UNUSED = 0x7FFF  # MANUAL_CONTROL: axis not used
FORCE_DISARM = 21196  # ARM_DISARM param2 that forces a disarm in flight (PX4, ArduPilot)
#: the HEARTBEAT vehicle type of each frame
MAV_TYPES = {"quad_plus": mavlink.MAV_TYPE_QUADROTOR, "quad_x": mavlink.MAV_TYPE_QUADROTOR,
             "hexa": mavlink.MAV_TYPE_HEXAROTOR}


def enu_flu_from_ned_frd(q_wxyz: Iterable[float]) -> Rotation:
    """A MAVLink attitude quaternion (w, x, y, z; body FRD in NED) -> base_link in world."""
    w, x, y, z = (float(v) for v in q_wxyz)
    r_ned_frd = Rotation.from_quat([x, y, z, w]).as_matrix()
    return Rotation.from_matrix(ENU_FROM_NED @ r_ned_frd @ FRD_FROM_FLU)


def ned_frd_from_enu_flu(q_xyzw: Iterable[float]) -> Rotation:
    r_enu_flu = Rotation.from_quat(np.asarray(list(q_xyzw), float)).as_matrix()
    return Rotation.from_matrix(ENU_FROM_NED @ r_enu_flu @ FRD_FROM_FLU)


@dataclass(frozen=True)
class VehicleStatus:
    """What the vehicle reports over MAVLink."""

    time_s: float
    orientation_xyzw: tuple[float, float, float, float]  # base_link in world (ENU/FLU)
    body_rates_rad_s: tuple[float, float, float]  # FLU
    armed: bool
    failsafe: bool


class MavlinkVehicle:
    """Vehicle-side MAVLink endpoint logic (no socket: datagrams in, datagrams out).

    Counters: `datagrams`, `messages`, `commands`, `bad_data`, `truncated`, `oversized`,
    `unsupported`, `wrong_target`, `rejected_sender`, `arm_requests`, `disarm_denied`,
    `arm_refused`.
    """

    COUNTERS = ("datagrams", "messages", "commands", "bad_data", "truncated", "oversized",
                "unsupported", "wrong_target", "rejected_sender", "arm_requests",
                "disarm_denied", "arm_refused")

    def __init__(self, sticks: StickMapping, system_id: int = 1, component_id: int = 1,
                 vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR,
                 allowed_senders: Iterable[str] = ("127.0.0.1",),
                 max_datagram_bytes: int = 2048, refuse_arms: int = 0) -> None:
        self.sticks = sticks
        self.system_id = system_id
        self.component_id = component_id
        self.vehicle_type = vehicle_type
        self.peers = PeerFilter(allowed_senders)
        self.max_datagram_bytes = max_datagram_bytes
        self.counters: collections.Counter = collections.Counter({k: 0 for k in self.COUNTERS})
        self.ground_station: tuple[str, int] | None = None
        self._tx = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.refuse_arms = refuse_arms  # arm requests still to refuse
        self._arm_request = False
        self._last: RadioCommand | None = None
        self.replies: list[bytes] = []  # COMMAND_ACKs waiting to be sent

    def reset(self) -> None:
        self._arm_request = False
        self._last = None

    # --- input -----------------------------------------------------------------------------

    def feed(self, data: bytes, sender: tuple[str, int], t_s: float,
             landed: bool = True) -> list[RadioCommand]:
        """One datagram -> the commands it carries (usually zero or one); `landed` says
        whether the vehicle rests on the floor (an unforced disarm is refused otherwise)."""
        if not self.peers.accepts(sender[0]):
            self.counters["rejected_sender"] += 1
            return []
        if len(data) > self.max_datagram_bytes:
            self.counters["oversized"] += 1
            return []
        self.counters["datagrams"] += 1
        parser = mavlink.MAVLink(None, srcSystem=self.system_id, srcComponent=self.component_id)
        parser.robust_parsing = True
        try:
            messages = parser.parse_buffer(data) or []
        except mavlink.MAVError:
            self.counters["bad_data"] += 1
            return []
        if parser.buf_len() > 0:
            self.counters["truncated"] += 1
        out = []
        for msg in messages:
            if msg.get_type() == "BAD_DATA":
                self.counters["bad_data"] += 1
                continue
            self.counters["messages"] += 1
            cmd = self._handle(msg, sender, t_s, landed)
            if cmd is not None:
                self.counters["commands"] += 1
                out.append(cmd)
        return out

    def _targets_us(self, msg: mavlink.MAVLink_message, field: str = "target_system") -> bool:
        target = getattr(msg, field)
        if target in (0, self.system_id):
            return True
        self.counters["wrong_target"] += 1
        return False

    def _handle(self, msg: mavlink.MAVLink_message, sender: tuple[str, int],
                t_s: float, landed: bool) -> RadioCommand | None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.ground_station = sender
            return None
        if kind == "SET_ATTITUDE_TARGET":
            if not self._targets_us(msg):
                return None
            self.ground_station = sender
            return self._attitude_target(msg, t_s)
        if kind == "MANUAL_CONTROL":
            if not self._targets_us(msg, "target"):
                return None
            self.ground_station = sender
            return self._manual_control(msg, t_s)
        if kind == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if not self._targets_us(msg):
                return None
            self.ground_station = sender
            self.counters["arm_requests"] += 1
            arm = msg.param1 >= 0.5
            denied = not arm and self._arm_request and not landed and \
                round(msg.param2) != FORCE_DISARM
            refused = arm and not self._arm_request and self.refuse_arms > 0
            result = mavlink.MAV_RESULT_DENIED if denied else \
                mavlink.MAV_RESULT_TEMPORARILY_REJECTED if refused else \
                mavlink.MAV_RESULT_ACCEPTED
            ack = self._tx.command_ack_encode(msg.command, result, 0, 0,
                                              msg.get_srcSystem(), msg.get_srcComponent())
            self.replies.append(bytes(ack.pack(self._tx)))
            if denied or refused:
                self.counters["disarm_denied" if denied else "arm_refused"] += 1
                self.refuse_arms -= refused
                return None
            self._arm_request = arm
            last = self._last.command if self._last is not None else \
                AttitudeThrustCommand.disarmed(t_s)
            return self._remember(AttitudeThrustCommand(
                t_s, last.roll_rad, last.pitch_rad, last.yaw_rate_rad_s, last.thrust,
                self._arm_request), None if self._last is None else self._last.yaw_rad)
        self.counters["unsupported"] += 1
        return None

    def _remember(self, cmd: AttitudeThrustCommand, yaw_rad: float | None) -> RadioCommand:
        self._last = RadioCommand(cmd, "mavlink", yaw_rad)
        return self._last

    def _attitude_target(self, msg: mavlink.MAVLink_message, t_s: float) -> RadioCommand | None:
        mask = msg.type_mask
        if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            self.counters["unsupported"] += 1
            return None
        values = [*msg.q, msg.thrust, msg.body_yaw_rate]
        if not all(math.isfinite(v) for v in values) or abs(np.linalg.norm(msg.q) - 1) > 1e-2:
            self.counters["bad_data"] += 1
            return None
        yaw, pitch, roll = enu_flu_from_ned_frd(msg.q).as_euler("ZYX")
        if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
            thrust = self._last.command.thrust if self._last is not None else 0.0
        else:
            thrust = min(1.0, max(0.0, float(msg.thrust)))
        if mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE:
            yaw_rate, yaw_target = 0.0, float(yaw)
        else:
            yaw_rate, yaw_target = -float(msg.body_yaw_rate), None
        return self._remember(AttitudeThrustCommand(
            t_s, float(roll), float(pitch), yaw_rate, thrust, self._arm_request), yaw_target)

    def _manual_control(self, msg: mavlink.MAVLink_message, t_s: float) -> RadioCommand:
        def axis(value: int) -> float:
            return 0.0 if value == INT16_UNUSED else max(-1.0, min(1.0, value / 1000.0))

        tilt, yaw_rate = self.sticks.max_tilt_rad, self.sticks.max_yaw_rate_rad_s
        thrust = 0.0 if msg.z == INT16_UNUSED else max(0.0, min(1.0, msg.z / 1000.0))
        return self._remember(AttitudeThrustCommand(
            t_s, axis(msg.y) * tilt, axis(msg.x) * tilt, -axis(msg.r) * yaw_rate, thrust,
            self._arm_request), None)

    # --- output ----------------------------------------------------------------------------

    def heartbeat(self, status: VehicleStatus) -> bytes:
        base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | \
            mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if status.armed:
            base_mode |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if status.failsafe:
            state = mavlink.MAV_STATE_CRITICAL
        else:
            state = mavlink.MAV_STATE_ACTIVE if status.armed else mavlink.MAV_STATE_STANDBY
        msg = self._tx.heartbeat_encode(self.vehicle_type, mavlink.MAV_AUTOPILOT_GENERIC,
                                        base_mode, 0, state)
        return bytes(msg.pack(self._tx))

    def attitude(self, status: VehicleStatus) -> bytes:
        yaw, pitch, roll = ned_frd_from_enu_flu(status.orientation_xyzw).as_euler("ZYX")
        p, q, r = status.body_rates_rad_s
        msg = self._tx.attitude_encode(int(status.time_s * 1000) & 0xFFFFFFFF, float(roll),
                                       float(pitch), float(yaw), p, -q, -r)
        return bytes(msg.pack(self._tx))
