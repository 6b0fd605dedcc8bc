"""A small, deterministic fuzzer for every parser of outside data in the project.

No installed library fuzzes Python code without instrumentation (atheris is not available),
so this is a plain mutation fuzzer written here: each `Target` generates cases from a seeded
`random.Random` (structure-aware inputs built from the wire layout, then byte- or text-level
mutations of them: bit flips, interesting integers and IEEE-754 values, insertions,
deletions, truncation, duplication, random garbage) and checks one parser with them.

A case ends in one of three ways:

- **accepted**: the parser returned a result, and the result passed the target's property
  checks (finite values, values in range, every datagram counted once, ...);
- **rejected**: the parser raised the typed error it documents (`Target.clean`);
- **failure**: any other exception, or a `PropertyViolationError` (a result that must not be).

`run_target(target, cases, seed)` gives a `TargetReport` (counts, failures with the input
that caused them, the slowest case); the tests (`test/fuzz/`) run a bounded number of cases
per target, `uav-corridor bench fuzz --cases N` runs many more. Same seed, same cases.
Node message callbacks are fuzzed in-process by the tests (they need rclpy); this module
stays free of rclpy except for serialising messages into the sample bag, imported lazily.
"""

from __future__ import annotations

import math
import random
import struct
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: IEEE-754 doubles that break careless numeric code.
INTERESTING_FLOATS = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324, 1e9,
                      -1e9, 1.0, -1.0, 3.4e38)
INTERESTING_INTS = (0, 1, 0x7F, 0x80, 0xFF, 0x7FFF, 0x8000, 0xFFFF, 0x7FFFFFFF, 0x80000000,
                    0xFFFFFFFF)
#: YAML scalars that break careless loaders (non-finite, huge, wrong type, empty, aliases).
YAML_SCALARS = (".nan", ".inf", "-.inf", "-1", "0", "1e400", "99999999999999999999999999",
                "[]", "{}", "null", "true", "'x'", "!!binary AAEC", "[1, [2, [3]]]", "~",
                "0x1F", "1.5", "'\\0'", "\"\\xff\"", "&a [*a]", "-0.0")


class PropertyViolationError(AssertionError):
    """A parser result that must not happen (non-finite value, out of range, miscounted)."""


def require(condition: bool, text: str) -> None:
    if not condition:
        raise PropertyViolationError(text)


def all_finite(values: Iterable[float]) -> bool:
    return all(math.isfinite(float(v)) for v in values)


# --- mutators ------------------------------------------------------------------------------

def mutate_bytes(data: bytes, rng: random.Random, max_len: int = 4096,
                 rounds: int | None = None) -> bytes:
    """1-4 random byte-level mutations of `data` (result at most `max_len` bytes)."""
    buf = bytearray(data)
    for _ in range(rounds if rounds is not None else rng.randint(1, 4)):
        op = rng.randrange(11)
        pos = rng.randrange(len(buf) + 1)
        if op == 0 and buf:  # flip one bit
            p = rng.randrange(len(buf))
            buf[p] ^= 1 << rng.randrange(8)
        elif op == 1 and buf:  # an interesting byte
            buf[rng.randrange(len(buf))] = rng.choice((0, 1, 0x7F, 0x80, 0xFE, 0xFF))
        elif op == 2:  # insert random bytes
            buf[pos:pos] = rng.randbytes(rng.randint(1, 16))
        elif op == 3 and buf:  # delete a range
            del buf[pos:pos + rng.randint(1, 16)]
        elif op == 4:  # truncate
            del buf[pos:]
        elif op == 5 and buf:  # duplicate a range
            start = rng.randrange(len(buf))
            buf[pos:pos] = buf[start:start + rng.randint(1, 32)]
        elif op == 6:  # an interesting double, either byte order
            value = struct.pack(rng.choice("<>") + "d", rng.choice(INTERESTING_FLOATS))
            buf[pos:pos + 8] = value
        elif op == 7:  # an interesting float32
            buf[pos:pos + 4] = struct.pack(rng.choice("<>") + "f", rng.choice(
                (math.nan, math.inf, -math.inf, -0.0, 3.4e38, 1e-45)))
        elif op == 8:  # an interesting 16/32-bit integer
            width = rng.choice((2, 4))
            value = rng.choice(INTERESTING_INTS) & ((1 << (8 * width)) - 1)
            buf[pos:pos + width] = value.to_bytes(width, rng.choice(("little", "big")))
        elif op == 9:  # overwrite a run with garbage
            n = rng.randint(1, 64)
            buf[pos:pos + n] = rng.randbytes(n)
        else:  # append garbage
            buf += rng.randbytes(rng.randint(1, 32))
    return bytes(buf[:max_len])


def mutate_text(text: str, rng: random.Random) -> bytes:
    """1-3 YAML-aware mutations of a text file; returns bytes (may not be valid UTF-8)."""
    lines = text.splitlines()
    for _ in range(rng.randint(1, 3)):
        op = rng.randrange(8)
        i = rng.randrange(len(lines)) if lines else 0
        if not lines:
            lines = [rng.choice(YAML_SCALARS)]
        elif op <= 2:  # replace a value (after the first ':' or '-') by an evil scalar
            line = lines[i]
            cut = max(line.find(": "), line.find("- "))
            head = line[:cut + 2] if cut >= 0 else line.split(":")[0] + ": "
            lines[i] = head + rng.choice(YAML_SCALARS)
        elif op == 3:
            del lines[i]
        elif op == 4:
            lines.insert(i, lines[rng.randrange(len(lines))])
        elif op == 5:
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == 6:  # indentation damage
            lines[i] = " " * rng.randint(0, 6) + lines[i].lstrip()
        else:
            lines.insert(i, "  " * rng.randint(0, 3) + rng.choice(
                ("x: 1", "? [a]", "- - -", "[" * rng.randint(1, 200), "{a: {b: {c: [}}",
                 "key: &anchor value", "other: *anchor", "!!python/object:os.system {}")))
    data = "\n".join(lines).encode()
    if rng.random() < 0.15:  # byte-level damage too (invalid UTF-8, NULs, truncation)
        data = mutate_bytes(data, rng, max_len=1 << 16)
    if rng.random() < 0.01:  # pathological nesting
        data = b"a: " + b"[" * rng.randint(200, 1500)
    return data


def random_float(rng: random.Random, scale: float = 1e3) -> float:
    """Mostly plausible values, sometimes an interesting one."""
    if rng.random() < 0.2:
        return rng.choice(INTERESTING_FLOATS)
    return rng.uniform(-scale, scale)


# --- the runner ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Failure:
    """A case that ended in an unexpected exception or a property violation."""

    target: str
    case: int
    error: str
    input_excerpt: str


@dataclass
class TargetReport:
    name: str
    cases: int = 0
    accepted: int = 0
    rejected: int = 0
    failures: list[Failure] = field(default_factory=list)
    failure_count: int = 0
    #: failure count per exception type (all failures, also those not kept)
    kinds: dict[str, int] = field(default_factory=dict)
    slowest_case_s: float = 0.0
    total_s: float = 0.0


@dataclass
class Target:
    """One parser under fuzzing: `generate(rng)` -> input, `check(input)` -> None (accepted)
    or raises (a `clean` error = rejected; anything else = failure)."""

    name: str
    description: str
    generate: Callable[[random.Random], Any]
    check: Callable[[Any], None]
    clean: tuple[type[BaseException], ...]
    close: Callable[[], None] = lambda: None


def excerpt(value: Any, limit: int = 160) -> str:
    if isinstance(value, (bytes, bytearray)):
        text = bytes(value[:limit // 2]).hex()
        return text + ("..." if len(value) > limit // 2 else "") + f" ({len(value)} bytes)"
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."


def run_target(target: Target, cases: int, seed: int = 0, keep_failures: int = 20,
               is_known: Callable[[Failure], bool] | None = None) -> TargetReport:
    """Run `cases` generated inputs through one target (deterministic for a seed).

    Failures that `is_known` recognises (findings already reported) are counted but not kept.
    """
    rng = random.Random(f"{target.name}:{seed}")
    report = TargetReport(target.name)
    start = time.perf_counter()
    for index in range(cases):
        value = target.generate(rng)
        t0 = time.perf_counter()
        try:
            target.check(value)
        except target.clean:
            report.rejected += 1
        except (Exception, RecursionError) as exc:
            failure = Failure(target.name, index, f"{type(exc).__name__}: {exc}"[:300],
                              excerpt(value))
            report.failure_count += 1
            report.kinds[type(exc).__name__] = report.kinds.get(type(exc).__name__, 0) + 1
            if (is_known is None or not is_known(failure)) and \
                    len(report.failures) < keep_failures:
                report.failures.append(failure)
        else:
            report.accepted += 1
        report.slowest_case_s = max(report.slowest_case_s, time.perf_counter() - t0)
        report.cases += 1
    report.total_s = time.perf_counter() - start
    return report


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
    from uav_corridor.protocols import dsm

    def generate(rng: random.Random) -> tuple[bytes, float, float]:
        frames = b"".join(_dsm_frame(rng) for _ in range(rng.randint(1, 40)))
        if rng.random() < 0.3:
            frames = mutate_bytes(frames, rng, max_len=1024)
        byte_time_us = rng.choice((dsm.BYTE_TIME_S * 1e6, 0.0, 6000.0, -1.0, 1e9))
        return frames, rng.choice((0.0, 1e7, -1e6, 1e15)), byte_time_us

    def check(case: tuple[bytes, float, float]) -> None:
        data, start_us, byte_time_us = case
        decoder = dsm.DsmStreamDecoder()
        for result in decoder.feed_bytes(data, start_us, byte_time_us):
            require(all(800 <= v <= 2200 for v in result.values_us),
                    f"decoded pulse widths out of range: {result.values_us}")
            require(len(result.values_us) <= dsm.MAX_CHANNELS, "too many channels")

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


# --- YAML files --------------------------------------------------------------------------------

class _Scratch:
    """One temporary directory per target, removed by `close`."""

    def __init__(self, prefix: str) -> None:
        self._dir = tempfile.TemporaryDirectory(prefix=f"uav_corridor_fuzz_{prefix}_")
        self.path = Path(self._dir.name)

    def close(self) -> None:
        self._dir.cleanup()


def camera_info_yaml() -> Target:
    """CameraModel.load on damaged camera_info YAML; an accepted model must be usable."""
    import numpy as np

    from uav_corridor.common.camera_model import CameraInfoError, CameraModel
    from uav_corridor.util.paths import config_file

    original = config_file("camera.yaml").read_text()
    scratch = _Scratch("camera")
    path = scratch.path / "camera.yaml"

    def generate(rng: random.Random) -> bytes:
        return mutate_text(original, rng)

    def check(data: bytes) -> None:
        path.write_bytes(data)
        model = CameraModel.load(path)
        pixels = model.undistort_pixels(np.array([[0.0, 0.0], [model.cx, model.cy]]))
        require(bool(np.all(np.isfinite(model.K))), "non-finite K")
        require(pixels.shape == (2, 2), "undistort_pixels shape")

    return Target("vision.CameraModel.load", "vision/camera.py CameraModel.load()", generate,
                  check, (CameraInfoError,), scratch.close)


GRAPH_SEED = """\
graph: fuzz
use_sim_time: true
params_files: [mocap_bridge.yaml]
environment: {RCUTILS_COLORIZED_OUTPUT: "0"}
nodes:
  - node: mocap_bridge
    name: vicon
    namespace: /lab
    parameters: {port: 51001, stream: {latency_s: 0.004}}
    remappings: {mocap/uav/pose: uav/pose}
    restart: on-failure
    max_restarts: 2
  - node: velocity_observer
    params_files: [velocity_observer.yaml]
    required: false
"""


def graph_file() -> Target:
    from uav_corridor.graph.spec import GraphFileError, load_graph
    from uav_corridor.util.paths import config_dir

    scratch = _Scratch("graph")
    path = scratch.path / "graph.yaml"
    import re

    name_ok = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

    def generate(rng: random.Random) -> bytes:
        return mutate_text(GRAPH_SEED, rng)

    def check(data: bytes) -> None:
        path.write_bytes(data)
        spec = load_graph(path, config_dir())
        require(bool(spec.nodes), "graph without nodes accepted")
        for node in spec.nodes:
            require(bool(name_ok.match(node.name)), f"invalid node name {node.name!r} accepted")
            require("\n" not in node.namespace, f"namespace {node.namespace!r} accepted")
            require(all(k and "\0" not in k + v and "=" not in k
                        for k, v in spec.environment.items()),
                    f"environment {spec.environment!r} cannot be passed to a process")

    return Target("graph.load_graph", "graph/spec.py load_graph()", generate, check,
                  (GraphFileError,), scratch.close)


# --- MCAP ------------------------------------------------------------------------------------

def write_small_bag(path: Path, rounds: int = 6) -> list[tuple[str, int]]:
    """A small multi-chunk MCAP bag of project messages; returns (topic, log ns) in order."""
    from uav_corridor.bag.writer import BagWriter, WriterOptions
    from uav_corridor.tools.samples.messages import project_messages

    t0 = 1_704_067_200_000_000_000
    written = []
    skip = {"/camera/image_raw", "/vision/debug_image", "/sim/camera/image_raw"}
    with BagWriter(path, WriterOptions(chunk_size_bytes=1024)) as writer:
        for i in range(rounds):
            for k, (topic, msg) in enumerate(project_messages(i, t0 + i * 10**7).items()):
                if topic in skip:
                    continue
                t_ns = t0 + i * 10**7 + k * 1000
                writer.write_message(topic, msg, t_ns)
                written.append((topic, t_ns))
    return written


def mcap_reader() -> Target:
    """BagReader on truncated, bit-flipped and garbage-overwritten copies of a small bag.

    Properties: nothing but BagError escapes; what is read from a damaged copy was in the
    original (same topic and log time); a copy cut short yields a prefix of the original.
    """
    import logging

    from uav_corridor.bag.errors import BagError
    from uav_corridor.bag.reader import BagReader

    scratch = _Scratch("mcap")
    reader_log = logging.getLogger("uav_corridor.bag.reader")
    level = reader_log.level
    reader_log.setLevel(logging.ERROR)  # skipped-channel warnings are expected by the dozen

    def close() -> None:
        reader_log.setLevel(level)
        scratch.close()

    source = scratch.path / "source.mcap"
    written = write_small_bag(source)
    original = source.read_bytes()
    known = set(written)
    path = scratch.path / "damaged.mcap"

    def generate(rng: random.Random) -> tuple[str, bytes]:
        kind = rng.choice(("truncate", "flip", "garbage", "mutate"))
        data = bytearray(original)
        if kind == "truncate":
            data = data[:rng.randrange(len(data))]
        elif kind == "flip":
            for _ in range(rng.randint(1, 8)):
                p = rng.randrange(len(data))
                data[p] ^= 1 << rng.randrange(8)
        elif kind == "garbage":
            p, n = rng.randrange(len(data)), rng.randint(1, 512)
            data[p:p + n] = rng.randbytes(n)
        else:
            data = bytearray(original[:8] + mutate_bytes(original[8:], rng, len(original) * 2))
        return kind, bytes(data)

    def check(case: tuple[str, bytes]) -> None:
        kind, data = case
        path.write_bytes(data)
        reader = BagReader(path)
        reader.summary()
        got = [(m.topic, m.time_ns) for m in reader.read()]
        require(set(got) <= known, "a message that was never written came out")
        if kind == "truncate":
            require(got == written[:len(got)], "a truncated bag is not a prefix of the original")

    return Target("bag.BagReader", "bag/reader.py BagReader summary()+read()", generate, check,
                  (BagError,), close)


#: every target, in report order
TARGETS: dict[str, Callable[[], Target]] = {
    "vicon": vicon_decoder,
    "mocap": mocap_stream,
    "dsm_frame": dsm_frame_decoder,
    "dsm_stream": dsm_stream_decoder,
    "dsm_receiver": dsm_receiver,
    "mavlink_vehicle": mavlink_vehicle,
    "mavlink_gcs": mavlink_ground_station,
    "link_url": link_url,
    "camera_info": camera_info_yaml,
    "graph": graph_file,
    "mcap": mcap_reader,
}

#: relative cost of a case per target (the bench and tests scale case counts by it)
CASE_WEIGHT: dict[str, float] = {"mcap": 0.1, "camera_info": 0.2, "graph": 0.2,
                                 "dsm_stream": 0.3, "mavlink_vehicle": 0.5, "mavlink_gcs": 0.5}


def cases_for(name: str, cases: int) -> int:
    return max(1, round(cases * CASE_WEIGHT.get(name, 1.0)))
