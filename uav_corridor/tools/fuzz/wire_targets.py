"""Fuzz targets of the wire protocols: Vicon datagrams and the mocap stream, DSM frames,
streams and the sim's receiver, MAVLink on both sides, and link URLs."""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Sequence
from typing import Any

from uav_corridor.tools.fuzz.engine import (
    Target,
    all_finite,
    mutate_bytes,
    random_float,
    require,
)

# --- Vicon -----------------------------------------------------------------------------------

def _vicon_datagram(rng: random.Random) -> bytes:
    """A Vicon object-stream datagram built from the layout, sometimes subtly wrong."""
    n = rng.choice((0, 1, 1, 2, 3, 5))
    declared = n if rng.random() < 0.9 else rng.randrange(256)
    out = struct.pack("<IB", rng.choice((rng.randrange(2**32), rng.randrange(100))), declared)
    for _ in range(n):
        item_id = 0 if rng.random() < 0.9 else rng.randrange(256)
        size = 72 if rng.random() < 0.9 else rng.choice((0, 4, 71, 73, 0xFFFF))
        name = rng.choice((b"uav", b"wand", b"", b"x" * 24, b"\xff\xfe", "Объект".encode(),
                           b"a\0b", rng.randbytes(rng.randint(1, 24))))
        values = [random_float(rng, 5e3) for _ in range(6)]
        if rng.random() < 0.1:
            values = [0.0] * 6  # occluded
        out += struct.pack("<BH", item_id, size) + name[:24].ljust(24, b"\0")
        out += struct.pack("<6d", *values)
    if rng.random() < 0.5:
        out = out.ljust(1024, b"\0")
    if rng.random() < 0.4:
        out = mutate_bytes(out, rng, max_len=2048)
    return out


def vicon_decoder() -> Target:
    from uav_corridor.protocols import vicon

    def check(data: bytes) -> None:
        packet = vicon.decode(data)
        require(0 <= packet.frame_number < 2**32, "frame number out of uint32")
        for obj in packet.objects:
            require(bool(obj.name), "empty object name accepted")
            require(all_finite(obj.translation_mm + obj.rotation_xyz_rad),
                    "non-finite object values accepted")
            q = obj.quaternion_xyzw()
            require(all_finite(q) and abs(float((q ** 2).sum()) - 1.0) < 1e-6,
                    f"quaternion {q} of an accepted object is not a unit quaternion")

    return Target("vicon.decode", "protocols/vicon.py decode()", _vicon_datagram, check,
                  (vicon.ViconPacketError,))


_SENDERS = ("127.0.0.1", "127.0.0.1", "127.0.0.1", "127.0.0.2", "10.0.0.7", "")


def mocap_stream() -> Target:
    """MocapStream.ingest: every datagram lands in exactly one counter; poses are finite."""
    import numpy as np

    from uav_corridor.mocap.stream import MocapStream, MocapStreamConfig

    stream = MocapStream(MocapStreamConfig())
    clock = [0.0]
    outcome_keys = ("rejected_sender", "malformed", "duplicate", "out_of_order", "frames")

    def generate(rng: random.Random) -> tuple[bytes, str, float]:
        clock[0] += rng.choice((0.01, 0.01, 0.0, -0.5, 1e6, 0.001))
        return _vicon_datagram(rng), rng.choice(_SENDERS), clock[0]

    def check(case: tuple[bytes, str, float]) -> None:
        data, sender, t_s = case
        before = sum(stream.counters[k] for k in outcome_keys)
        poses = stream.ingest(data, sender, t_s)
        after = sum(stream.counters[k] for k in outcome_keys)
        require(after == before + 1, f"datagram counted {after - before} times")
        for pose in poses:
            m = pose.measurement
            require(math.isfinite(m.stamp_s) and bool(np.all(np.isfinite(m.position_m)))
                    and bool(np.all(np.isfinite(m.orientation_xyzw))),
                    "non-finite pose published")
        if sender != "127.0.0.1":
            require(not poses, f"pose accepted from non-allowed sender {sender!r}")

    return Target("mocap.stream", "mocap/stream.py MocapStream.ingest()", generate, check, ())


# --- DSM ---------------------------------------------------------------------------------------

_DSM_SYSTEMS = (0x01, 0x12, 0xA2, 0xB2)


def _dsm_frame(rng: random.Random) -> bytes:
    system = rng.choice(_DSM_SYSTEMS) if rng.random() < 0.85 else rng.randrange(256)
    words = []
    for slot in range(7):
        r = rng.random()
        if r < 0.6:
            words.append(((slot if rng.random() < 0.9 else rng.randrange(16)) << 11)
                         | rng.randrange(2048) | (0x8000 if rng.random() < 0.1 else 0))
        elif r < 0.8:
            words.append(0xFFFF)
        else:
            words.append(rng.randrange(0x10000))
    frame = bytes([rng.randrange(256), system]) + struct.pack(">7H", *words)
    if rng.random() < 0.3:
        frame = mutate_bytes(frame, rng, max_len=64)
    return frame


def dsm_frame_decoder() -> Target:
    from uav_corridor.protocols import dsm

    def generate(rng: random.Random) -> tuple[bytes, int]:
        return _dsm_frame(rng), rng.choice((10, 11, 11, 12))

    def check(case: tuple[bytes, int]) -> None:
        frame, bits = case
        decoded = dsm.decode_frame(frame, bits)
        limit = (1 << bits) - 1 if bits == 11 else 1023
        for channel, value in decoded.channels.items():
            require(0 <= channel < 64 and 0 <= value <= max(limit, 2047),
                    f"channel {channel} value {value} out of range")

    return Target("dsm.decode_frame", "protocols/dsm.py decode_frame()", generate, check,
                  (dsm.DsmFrameError,))


def dsm_stream_decoder() -> Target:
    """The PX4-style byte-stream decoder fed frame schedules with damage and odd timing."""
    from uav_corridor.protocols import dsm, dsm_stream

    def generate(rng: random.Random) -> tuple[bytes, float, float]:
        frames = b"".join(_dsm_frame(rng) for _ in range(rng.randint(1, 40)))
        if rng.random() < 0.3:
            frames = mutate_bytes(frames, rng, max_len=1024)
        byte_time_us = rng.choice((dsm.BYTE_TIME_S * 1e6, 0.0, 6000.0, -1.0, 1e9))
        return frames, rng.choice((0.0, 1e7, -1e6, 1e15)), byte_time_us

    def check(case: tuple[bytes, float, float]) -> None:
        data, start_us, byte_time_us = case
        decoder = dsm_stream.DsmStreamDecoder()
        for result in decoder.feed_bytes(data, start_us, byte_time_us):
            require(all(800 <= v <= 2200 for v in result.values_us),
                    f"decoded pulse widths out of range: {result.values_us}")
            require(len(result.values_us) <= dsm_stream.MAX_CHANNELS, "too many channels")

    return Target("dsm.stream", "protocols/dsm.py DsmStreamDecoder.feed_bytes()", generate,
                  check, ())


def dsm_receiver() -> Target:
    """The sim's DSM2 receiver: one counter per datagram; commands finite and in range."""
    from uav_corridor.protocols.rc import StickMapping
    from uav_corridor.sim.radio import DsmReceiver

    receiver = DsmReceiver(StickMapping())
    outcome_keys = ("rejected_sender", "truncated", "oversized", "unknown_system",
                    "malformed", "frames")

    def generate(rng: random.Random) -> tuple[bytes, str]:
        return _dsm_frame(rng), rng.choice(_SENDERS)

    def check(case: tuple[bytes, str]) -> None:
        data, sender = case
        before = sum(receiver.counters[k] for k in outcome_keys)
        out = receiver.feed(data, sender, 1.0)
        after = sum(receiver.counters[k] for k in outcome_keys)
        require(after == before + 1, f"datagram counted {after - before} times")
        if out is not None:
            cmd = out.command
            require(cmd.is_finite() and 0.0 <= cmd.thrust <= 1.0
                    and abs(cmd.roll_rad) <= math.pi and abs(cmd.pitch_rad) <= math.pi,
                    f"command out of range: {cmd}")
            require(sender == "127.0.0.1", f"command accepted from {sender!r}")

    return Target("sim.radio.DsmReceiver", "sim/radio.py DsmReceiver.feed()", generate, check,
                  ())


# --- MAVLink ---------------------------------------------------------------------------------

_MAV_RANGES = {"int8_t": (-128, 127), "uint8_t": (0, 255), "int16_t": (-32768, 32767),
               "uint16_t": (0, 65535), "int32_t": (-2**31, 2**31 - 1),
               "uint32_t": (0, 2**32 - 1), "int64_t": (-2**63, 2**63 - 1),
               "uint64_t": (0, 2**64 - 1)}


def _mav_value(rng: random.Random, kind: str) -> Any:
    if kind in ("float", "double"):
        return random_float(rng, 10.0)
    if kind == "char":
        return rng.randbytes(rng.randint(0, 8))
    lo, hi = _MAV_RANGES[kind]
    if rng.random() < 0.3:
        return rng.choice((lo, hi, 0, 1))
    return rng.randint(max(lo, -2000), min(hi, 2000))


def random_mavlink_packets(rng: random.Random, mavlink: Any, preferred: Sequence[str]) -> bytes:
    """1-3 MAVLink packets with valid CRCs and random field values (NaN, inf, extremes),
    of the preferred message types mostly, of any type sometimes; MAVLink 1 or 2."""
    sender = mavlink.MAVLink(None, srcSystem=rng.choice((255, 1, 0, 42)),
                             srcComponent=rng.choice((190, 1, 0)))
    if rng.random() < 0.2:
        sender.WIRE_PROTOCOL_VERSION = "1.0"
    out = b""
    for _ in range(rng.randint(1, 3)):
        if rng.random() < 0.8:
            cls = getattr(mavlink, f"MAVLink_{rng.choice(preferred).lower()}_message")
        else:
            cls = rng.choice(list(mavlink.mavlink_map.values()))
        lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
        values = []
        for name, kind in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            n = lengths.get(name, 0)
            if kind == "char":
                values.append(rng.randbytes(rng.randint(0, n or 1)))
            elif n:
                values.append([_mav_value(rng, kind) for _ in range(n)])
            else:
                values.append(_mav_value(rng, kind))
        if cls.__name__ == "MAVLink_set_attitude_target_message" and rng.random() < 0.5:
            values[4] = _unit_quaternion(rng)  # plausible attitude, random everything else
        try:
            out += bytes(cls(*values).pack(sender))
        except (struct.error, TypeError, ValueError, OverflowError):
            continue  # a value pymavlink cannot pack (the sender's problem, not the parser's)
    if rng.random() < 0.25:
        out = mutate_bytes(out, rng, max_len=4096)
    return out


def _unit_quaternion(rng: random.Random) -> list[float]:
    q = [rng.gauss(0.0, 1.0) for _ in range(4)]
    norm = math.sqrt(sum(v * v for v in q)) or 1.0
    return [v / norm for v in q]


def mavlink_vehicle() -> Target:
    """The sim's MAVLink receiver: commands out of it are finite and bounded."""
    from pymavlink.dialects.v20 import common as mavlink

    from uav_corridor.protocols.rc import StickMapping
    from uav_corridor.sim.mavlink_vehicle import MavlinkVehicle, VehicleStatus

    vehicle = MavlinkVehicle(StickMapping())
    kinds = ("SET_ATTITUDE_TARGET", "MANUAL_CONTROL", "COMMAND_LONG", "HEARTBEAT")
    status = VehicleStatus(1.0, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), False, False)

    def generate(rng: random.Random) -> tuple[bytes, str]:
        return random_mavlink_packets(rng, mavlink, kinds), rng.choice(_SENDERS)

    def check(case: tuple[bytes, str]) -> None:
        data, sender = case
        for out in vehicle.feed(data, (sender, 14550), 1.0):
            cmd = out.command
            require(cmd.is_finite() and 0.0 <= cmd.thrust <= 1.0, f"bad command {cmd}")
            require(abs(cmd.roll_rad) <= math.pi and abs(cmd.pitch_rad) <= math.pi,
                    f"attitude out of range {cmd}")
            require(out.yaw_rad is None or math.isfinite(out.yaw_rad), "non-finite yaw")
            require(sender == "127.0.0.1", f"command accepted from {sender!r}")
        vehicle.replies.clear()
        vehicle.heartbeat(status)

    return Target("sim.MavlinkVehicle", "sim/mavlink_vehicle.py MavlinkVehicle.feed()",
                  generate, check, ())


def mavlink_ground_station() -> Target:
    """The ground station's parser of vehicle telemetry (radio_bridge's reader thread)."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    from uav_corridor.protocols.mavlink import GroundStation, summarise

    class Sink:
        def write(self, data: bytes) -> int:
            return len(data)

    station = GroundStation(Sink(), target_system=0)
    kinds = ("HEARTBEAT", "ATTITUDE", "COMMAND_ACK", "STATUSTEXT")

    def generate(rng: random.Random) -> bytes:
        return random_mavlink_packets(rng, mavlink, kinds)

    def check(data: bytes) -> None:
        station.receive(data, 1.0)
        summary = summarise(station, 1.0)
        require(summary["link"] in ("waiting", "connected", "lost"), "bad link state")

    return Target("mavlink.GroundStation", "protocols/mavlink.py GroundStation.receive()",
                  generate, check, ())


def link_url() -> Target:
    from uav_corridor.control.link import LinkError, LinkUrl

    seeds = ("udpout:127.0.0.1:14560", "udpin:0.0.0.0:14550", "serial:/dev/ttyUSB0:57600")

    def generate(rng: random.Random) -> str:
        text = mutate_bytes(rng.choice(seeds).encode(), rng, max_len=64)
        return text.decode("utf-8", errors="replace")

    def check(url: str) -> None:
        parsed = LinkUrl.parse(url)
        require(parsed.kind in ("udpout", "udpin", "serial"), "unknown kind accepted")
        require(parsed.kind == "serial" or 0 <= parsed.port_or_baud < 65536, "bad port")

    return Target("control.link.LinkUrl", "control/link.py LinkUrl.parse()", generate, check,
                  (LinkError,))


