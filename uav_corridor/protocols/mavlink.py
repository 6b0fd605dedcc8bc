"""The MAVLink messages the ground station exchanges with the vehicle (pymavlink, MAVLink 2).

Ground station -> vehicle: HEARTBEAT (1 Hz, MAV_TYPE_GCS), SET_ATTITUDE_TARGET or
MANUAL_CONTROL (one per command), COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (when, is
`control.arming.ArmingHandshake`'s decision). Vehicle -> ground station: anything;
HEARTBEAT and ATTITUDE are tracked into a `VehicleState`, COMMAND_ACKs queued (`take_acks`),
undecodable bytes (pymavlink BAD_DATA) and sequence gaps into `LinkStats`. Recorded
telemetry (.tlog): `protocols.mavlink_tlog`.

Frames: MAVLink attitudes are FRD body in NED (roll right-wing-down, pitch nose-up, yaw
clockwise). Our command (uav_corridor.common.command) is FLU in ENU with positive pitch
nose-down and positive yaw rate to the left, so pitch and yaw rate change sign on the wire;
roll keeps its sign. The attitude quaternion carries roll and pitch with zero yaw: the yaw
channel is the body yaw rate (type_mask leaves it enabled), so the vehicle ignores q's yaw.

No sockets here: `GroundStation` writes encoded bytes to any object with `write(bytes)` and
parses the datagrams (or serial bytes) it is given (`uav_corridor.control.link` has the
UDP and serial links).
"""

from __future__ import annotations

import collections
import dataclasses
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.protocols.mavlink_tlog import (  # noqa: F401 (re-exported, as before)
    replay_bytes,
    tlog_records,
)

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink.MAV_COMP_ID_MISSIONPLANNER
#: SET_ATTITUDE_TARGET: roll and pitch rates ignored; attitude, yaw rate and thrust used.
ATTITUDE_TYPE_MASK = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                      | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)
#: MANUAL_CONTROL axis full scale.
MANUAL_FULL_SCALE = 1000
MESSAGE_KINDS = ("set_attitude_target", "manual_control")
_NON_VEHICLE_TYPES = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                      mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB,
                      mavlink.MAV_TYPE_CAMERA}


class MavlinkError(ValueError):
    """A message that cannot be turned into a command, or bad link settings."""


class Writer(Protocol):
    def write(self, data: bytes) -> Any: ...


# --- command <-> messages (both ends use these) ----------------------------------------------

def attitude_quaternion_wxyz(roll_rad: float, pitch_rad: float) -> list[float]:
    """Our roll/pitch (FLU, pitch nose-down positive) -> MAVLink q [w, x, y, z] (FRD/NED):
    q = Ry(-pitch) * Rx(roll) with zero yaw (written out: scipy costs 30 us per call here,
    on the 200 Hz path; the tests check it against scipy)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(-pitch_rad / 2), math.sin(-pitch_rad / 2)
    return [cp * cr, cp * sr, sp * cr, -sp * sr]


def quaternion_to_roll_pitch(q_wxyz: Iterable[float]) -> tuple[float, float]:
    """MAVLink q [w, x, y, z] -> our (roll_rad, pitch_rad)."""
    w, x, y, z = (float(v) for v in q_wxyz)
    if not all(math.isfinite(v) for v in (w, x, y, z)) or w * w + x * x + y * y + z * z < 0.25:
        raise MavlinkError("attitude quaternion is not finite or not a rotation")
    _, pitch_ned, roll = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")
    return float(roll), float(-pitch_ned)


def attitude_target_fields(cmd: AttitudeThrustCommand, time_boot_ms: int) -> dict[str, Any]:
    """SET_ATTITUDE_TARGET fields for a finite command (targets filled in by the sender)."""
    cmd.require_finite()
    return {"time_boot_ms": int(time_boot_ms) & 0xFFFFFFFF, "type_mask": ATTITUDE_TYPE_MASK,
            "q": attitude_quaternion_wxyz(cmd.roll_rad, cmd.pitch_rad),
            "body_roll_rate": 0.0, "body_pitch_rate": 0.0,
            "body_yaw_rate": -float(cmd.yaw_rate_rad_s),
            "thrust": min(1.0, max(0.0, float(cmd.thrust)))}


def attitude_target_to_command(msg: Any, stamp_s: float, armed: bool) -> AttitudeThrustCommand:
    """A received SET_ATTITUDE_TARGET -> command (the vehicle side of the link)."""
    roll, pitch = quaternion_to_roll_pitch(msg.q)
    yaw_rate = 0.0 if msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE \
        else -float(msg.body_yaw_rate)
    cmd = AttitudeThrustCommand(stamp_s, roll, pitch, yaw_rate, float(msg.thrust), armed)
    if not cmd.is_finite():
        raise MavlinkError("SET_ATTITUDE_TARGET has non-finite fields")
    return cmd


def manual_control_fields(cmd: AttitudeThrustCommand, max_tilt_rad: float,
                          max_yaw_rate_rad_s: float) -> dict[str, int]:
    """MANUAL_CONTROL axes: x pitch (+forward = nose down), y roll (+right), z thrust
    0..1000, r yaw (+clockwise), each -1000..1000 of the full-scale angle or rate."""
    cmd.require_finite()

    def scale(v: float, full: float) -> int:
        return round(max(-1.0, min(1.0, v / full)) * MANUAL_FULL_SCALE)

    return {"x": scale(cmd.pitch_rad, max_tilt_rad), "y": scale(cmd.roll_rad, max_tilt_rad),
            "z": round(min(1.0, max(0.0, cmd.thrust)) * MANUAL_FULL_SCALE),
            "r": scale(-cmd.yaw_rate_rad_s, max_yaw_rate_rad_s), "buttons": 0}


def manual_control_to_command(msg: Any, stamp_s: float, armed: bool, max_tilt_rad: float,
                              max_yaw_rate_rad_s: float) -> AttitudeThrustCommand:
    full = float(MANUAL_FULL_SCALE)
    return AttitudeThrustCommand(
        stamp_s, msg.y / full * max_tilt_rad, msg.x / full * max_tilt_rad,
        -msg.r / full * max_yaw_rate_rad_s, min(1.0, max(0.0, msg.z / full)), armed)


def is_arm_command(msg: Any) -> bool | None:
    """COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM -> True (arm) / False (disarm), else None."""
    if msg.get_type() != "COMMAND_LONG" or msg.command != mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
        return None
    return msg.param1 >= 0.5


# --- what we learn about the vehicle ---------------------------------------------------------

@dataclass(frozen=True)
class VehicleState:
    """The vehicle as its HEARTBEAT and ATTITUDE describe it (attitude FRD in NED, rad)."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    armed: bool
    heartbeats: int
    last_heartbeat_s: float
    roll_rad: float = float("nan")
    pitch_rad: float = float("nan")
    yaw_rad: float = float("nan")
    last_attitude_s: float = float("nan")
    arm_transitions: int = 0

    @property
    def type_name(self) -> str:
        return _enum_name("MAV_TYPE", self.mav_type)

    @property
    def autopilot_name(self) -> str:
        return _enum_name("MAV_AUTOPILOT", self.autopilot)


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum}_{value}"


@dataclass
class LinkStats:
    """Counters of the receive side of the link."""

    messages: int = 0
    bad_data_chunks: int = 0
    bad_data_bytes: int = 0
    truncated: int = 0
    lost_packets: int = 0
    by_type: collections.Counter = field(default_factory=collections.Counter)
    _last_seq: dict[tuple[int, int], int] = field(default_factory=dict)

    def count(self, msg: Any) -> None:
        kind = msg.get_type()
        self.by_type[kind] += 1
        if kind == "BAD_DATA":
            self.bad_data_chunks += 1
            self.bad_data_bytes += len(msg.data)
            return
        self.messages += 1
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = self._last_seq.get(key)
        if last is not None and seq != last:  # SiK radios repeat a seq for RADIO_STATUS
            self.lost_packets += (seq - last - 1) % 256
        self._last_seq[key] = seq


LINK_STATES = ("waiting", "connected", "lost")


class GroundStation:
    """The ground-station end of a MAVLink link: encodes what we send, parses what we get.

    `target_system` 0 means: the first vehicle whose HEARTBEAT arrives.
    """

    def __init__(self, writer: Writer | None = None, target_system: int = 0,
                 target_component: int = 1, source_system: int = GCS_SYSTEM_ID,
                 source_component: int = GCS_COMPONENT_ID,
                 heartbeat_timeout_s: float = 3.0) -> None:
        self._mav = mavlink.MAVLink(writer, srcSystem=source_system,
                                    srcComponent=source_component)
        self._ids = (source_system, source_component)
        self._rx = self._new_parser()
        self.target_system = target_system
        self.target_component = target_component
        self.heartbeat_timeout_s = heartbeat_timeout_s
        self.stats = LinkStats()
        self.vehicle: VehicleState | None = None
        self._fixed_target = target_system != 0
        #: COMMAND_ACKs from the vehicle not taken yet: (command, MAV_RESULT, receive time)
        self.acks: collections.deque[tuple[int, int, float]] = collections.deque(maxlen=32)

    def _new_parser(self) -> Any:
        parser = mavlink.MAVLink(None, srcSystem=self._ids[0], srcComponent=self._ids[1])
        parser.robust_parsing = True
        return parser

    # sending
    def send_heartbeat(self) -> None:
        self._mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                 mavlink.MAV_STATE_ACTIVE)

    def send_attitude_target(self, cmd: AttitudeThrustCommand, time_boot_ms: int) -> None:
        fields = attitude_target_fields(cmd, time_boot_ms)
        self._mav.set_attitude_target_send(target_system=self._target(),
                                           target_component=self.target_component, **fields)

    def send_manual_control(self, cmd: AttitudeThrustCommand, max_tilt_rad: float,
                            max_yaw_rate_rad_s: float) -> None:
        self._mav.manual_control_send(self._target(),
                                      **manual_control_fields(cmd, max_tilt_rad,
                                                              max_yaw_rate_rad_s))

    def send_arm(self, arm: bool) -> None:
        self._mav.command_long_send(self._target(), self.target_component,
                                    mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                    1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0)

    def _target(self) -> int:
        if self.target_system:
            return self.target_system
        return 1  # MAVLink's default vehicle id until one has spoken

    # receiving
    def receive(self, data: bytes, now_s: float, datagram: bool = True) -> list[Any]:
        """Parse bytes from the link; returns the messages, BAD_DATA included.

        `datagram`: the bytes are one UDP datagram, which carries whole packets, so whatever
        is left unparsed at its end is a truncated packet (counted as corrupted) and never
        swallows the next datagram. With `datagram=False` (a serial byte stream) packets may
        span calls.
        """
        try:
            msgs = self._rx.parse_buffer(data) or []
        except mavlink.MAVError as exc:  # robust parsing turns most errors into BAD_DATA
            msgs = [mavlink.MAVLink_bad_data(data, str(exc))]
        if datagram and self._rx.buf_len() > 0:
            self.stats.truncated += 1
            self._rx = self._new_parser()
        for msg in msgs:
            self.stats.count(msg)
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self._on_heartbeat(msg, now_s)
            elif kind == "ATTITUDE" and self._from_vehicle(msg):
                self._on_attitude(msg, now_s)
            elif kind == "COMMAND_ACK" and self._acked_by_vehicle(msg):
                self.acks.append((int(msg.command), int(msg.result), now_s))
        return msgs

    def take_acks(self, command: int) -> list[tuple[int, float]]:
        """The (MAV_RESULT, receive time) of the vehicle's COMMAND_ACKs of `command` since the
        last call; ACKs of other commands are dropped."""
        out = [(result, t) for cmd, result, t in self.acks if cmd == command]
        self.acks.clear()
        return out

    def _acked_by_vehicle(self, msg: Any) -> bool:
        """A COMMAND_ACK to us from the vehicle (or, before its first HEARTBEAT, from the
        system we target)."""
        if getattr(msg, "target_system", 0) not in (0, self._ids[0]):
            return False
        if self.vehicle is None:
            return self.target_system in (0, msg.get_srcSystem())
        return self._from_vehicle(msg)

    def _from_vehicle(self, msg: Any) -> bool:
        return self.vehicle is not None and msg.get_srcSystem() == self.vehicle.system_id \
            and msg.get_srcComponent() == self.vehicle.component_id

    def _on_heartbeat(self, msg: Any, now_s: float) -> None:
        if msg.type in _NON_VEHICLE_TYPES or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            return
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if self._fixed_target and sysid != self.target_system:
            return
        if self.vehicle is not None and (sysid, compid) != (self.vehicle.system_id,
                                                             self.vehicle.component_id):
            return  # first vehicle wins
        previous = self.vehicle
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.vehicle = VehicleState(
            system_id=sysid, component_id=compid, mav_type=msg.type, autopilot=msg.autopilot,
            base_mode=msg.base_mode, custom_mode=msg.custom_mode,
            system_status=msg.system_status,
            armed=armed,
            heartbeats=(previous.heartbeats if previous else 0) + 1, last_heartbeat_s=now_s,
            roll_rad=previous.roll_rad if previous else float("nan"),
            pitch_rad=previous.pitch_rad if previous else float("nan"),
            yaw_rad=previous.yaw_rad if previous else float("nan"),
            last_attitude_s=previous.last_attitude_s if previous else float("nan"),
            arm_transitions=(previous.arm_transitions + (armed != previous.armed)
                             if previous else 0))
        if not self._fixed_target:
            self.target_system = sysid
            self.target_component = compid

    def _on_attitude(self, msg: Any, now_s: float) -> None:
        assert self.vehicle is not None
        self.vehicle = dataclasses.replace(
            self.vehicle, roll_rad=float(msg.roll), pitch_rad=float(msg.pitch),
            yaw_rad=float(msg.yaw), last_attitude_s=now_s)

    def link_state(self, now_s: float) -> str:
        """'waiting' (no vehicle heartbeat yet), 'connected' or 'lost' (heartbeat too old)."""
        if self.vehicle is None:
            return "waiting"
        if now_s - self.vehicle.last_heartbeat_s > self.heartbeat_timeout_s:
            return "lost"
        return "connected"


def summarise(station: GroundStation, now_s: float) -> dict[str, str]:
    """Key figures of a ground station for diagnostics and reports."""
    out = {"link": station.link_state(now_s), "messages": str(station.stats.messages),
           "bad_data_chunks": str(station.stats.bad_data_chunks),
           "truncated_datagrams": str(station.stats.truncated),
           "lost_packets": str(station.stats.lost_packets)}
    v = station.vehicle
    if v is not None:
        out.update({"vehicle": f"{v.system_id}/{v.component_id}", "type": v.type_name,
                    "autopilot": v.autopilot_name, "armed": str(v.armed),
                    "heartbeats": str(v.heartbeats),
                    "arm_transitions": str(v.arm_transitions),
                    "attitude_frd_deg": f"{math.degrees(v.roll_rad):.1f} "
                                        f"{math.degrees(v.pitch_rad):.1f} "
                                        f"{math.degrees(v.yaw_rad):.1f}"})
    return out


