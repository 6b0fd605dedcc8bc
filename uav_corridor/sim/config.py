"""The simulator's configuration: one frozen dataclass tree, declared as sim_node's parameters.

Rates: the control, Vicon, ground-truth, clock and MAVLink telemetry rates must divide the
physics rate (ValueError otherwise); camera frames are taken at the first physics step at
or after each frame time (a camera is not synchronised to the physics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from uav_corridor.common.corridor import CorridorParams
from uav_corridor.common.platform import FRAMES
from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.flight_controller import FlightControllerConfig
from uav_corridor.sim.vicon_sender import ViconConfig
from uav_corridor.sim.world import DecorConfig, RoomConfig
from uav_corridor.util.config import param


@dataclass(frozen=True)
class RadioConfig:
    bind_address: str = param("127.0.0.1", "address the radio receivers bind to")
    dsm2_port: int = param(15000, "UDP port of the DSM2 receiver (0 = any free port)",
                           min=0, max=65535)
    mavlink_port: int = param(14560, "UDP port of the MAVLink receiver (0 = any free port)",
                              min=0, max=65535)
    allowed_senders: tuple[str, ...] = param(
        ("127.0.0.1",), "sender addresses radio datagrams are accepted from (empty = any)")
    dsm_firmware: str = param("px4", "whose DSM count -> microseconds mapping to emulate",
                              choices=tuple(FIRMWARE_MAPPINGS))
    mavlink_system_id: int = param(1, "the vehicle's MAVLink system id", min=1, max=255)
    mavlink_component_id: int = param(1, "the vehicle's MAVLink component id", min=1,
                                      max=255)
    mavlink_max_datagram_bytes: int = param(2048, "larger MAVLink datagrams are dropped",
                                            min=280, max=65507)
    heartbeat_rate_hz: float = param(1.0, "MAVLink HEARTBEAT rate to the ground station",
                                     min=0.1, max=100.0, unit="Hz")
    attitude_rate_hz: float = param(50.0, "MAVLink ATTITUDE rate to the ground station",
                                    min=1.0, max=1000.0, unit="Hz")
    sticks: StickMapping = field(default_factory=StickMapping)  # = radio_bridge's sticks.*


@dataclass(frozen=True)
class CameraConfig:
    enabled: bool = param(True, "render the onboard camera and serve the video link")
    rate_hz: float = param(30.0, "frame rate", min=0.1, max=120.0, unit="Hz")
    camera_info_url: str = param("", "camera_info YAML (path or file:// URL); empty = the "
                                 "package's config/camera.yaml")
    hfov_rad: float = param(0.0, "horizontal field of view overriding the camera_info "
                            "intrinsics (ideal pinhole, same size); 0 = use camera_info",
                            min=0.0, max=3.0, unit="rad")
    offset_m: tuple[float, ...] = param((0.05, 0.0, 0.0), "camera position in base_link (FLU)",
                                        unit="m")
    tilt_rad: float = param(0.0, "camera pitch below the body's x axis (positive looks down)",
                            min=-1.5, max=1.5, unit="rad")
    near_m: float = param(0.02, "near clipping distance", min=0.001, max=10.0, unit="m")
    far_m: float = param(50.0, "far clipping distance", min=1.0, max=1000.0, unit="m")
    video_host: str = param("127.0.0.1", "address the MJPEG video link listens on")
    video_port: int = param(8090, "TCP port of the MJPEG video link (0 = any free port)",
                            min=0, max=65535)
    jpeg_quality: int = param(85, "JPEG quality of the video link", min=1, max=100)
    publish_images: bool = param(False, "also publish /sim/camera/image_raw + camera_info")
    lockstep: bool = param(False, "physics waits for each frame to be rendered (every frame "
                           "is taken, repeatable; lowers the real-time factor)")

    def __post_init__(self) -> None:
        if len(self.offset_m) != 3:
            raise ValueError(f"camera.offset_m needs 3 values, got {self.offset_m}")
        if self.far_m <= self.near_m:
            raise ValueError("camera.far_m must exceed camera.near_m")


@dataclass(frozen=True)
class LockstepConfig:
    """Keep the simulation from running ahead of the ground station (fast mode on a loaded
    machine): physics waits while it is more than `max_lead_s` ahead of the state the newest
    command was computed from."""

    enabled: bool = param(False, "physics waits for the ground station's commands")
    command_topic: str = param("cmd/attitude_thrust", "command topic whose header stamps "
                               "(the state each command was computed from) pace the physics; "
                               "the command itself still arrives over the radio link")
    max_lead_s: float = param(0.05, "how far simulated time may run ahead of the newest "
                              "command's stamp", min=0.001, max=1.0, unit="s")
    creep_real_time_factor: float = param(
        0.2, "while ahead of the commands, physics still creeps at this real-time factor: the "
        "ground station's timers run on /clock, so time must move for it to answer",
        min=0.01, max=1.0)
    wall_timeout_s: float = param(0.5, "after this much wall time without a new command the "
                                  "sim runs on freely (paced at least to real time) until "
                                  "commands resume: a dead controller must not freeze the "
                                  "world", min=0.01, max=60.0, unit="s")


@dataclass(frozen=True)
class SimConfig:
    platform: str = param("micro_quad", "platform preset in config/platforms, or a YAML path")
    frame: str = param("", "rotor arrangement overriding the preset's (empty = preset's)",
                       choices=("", *FRAMES))
    physics_rate_hz: float = param(1000.0, "physics step rate", min=100.0, max=10000.0,
                                   unit="Hz")
    control_rate_hz: float = param(500.0, "onboard flight controller rate (divides the "
                                   "physics rate)", min=10.0, max=10000.0, unit="Hz")
    real_time_factor: float = param(1.0, "simulated seconds per wall-clock second "
                                    "(0 = as fast as possible)", min=0.0, max=1000.0)
    seed: int = param(0, "random seed (Vicon noise, drops, occlusions): same inputs, same "
                      "trajectory", min=0)
    start_position_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "start position of base_link in the world (raised to rest on the "
        "floor if lower)", unit="m")
    start_yaw_rad: float = param(0.0, "start heading", unit="rad")
    clock_rate_hz: float = param(1000.0, "/clock publication rate (divides the physics rate)",
                                 min=1.0, max=10000.0, unit="Hz")
    ground_truth_rate_hz: float = param(100.0, "/sim/ground_truth rate (divides the physics "
                                        "rate)", min=1.0, max=10000.0, unit="Hz")
    contact_debounce_s: float = param(0.1, "a contact must be gone this long before the same "
                                      "body counts as a new contact", min=0.0, max=10.0,
                                      unit="s")
    crash_speed_m_s: float = param(0.5, "contacts at or above this speed are reported as "
                                   "crashes", min=0.0, max=100.0, unit="m/s")
    corridor: CorridorParams = field(default_factory=CorridorParams)
    room: RoomConfig = field(default_factory=RoomConfig)
    decor: DecorConfig = field(default_factory=DecorConfig)
    vicon: ViconConfig = field(default_factory=ViconConfig)
    radio: RadioConfig = field(default_factory=RadioConfig)
    fc: FlightControllerConfig = field(default_factory=FlightControllerConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    lockstep: LockstepConfig = field(default_factory=LockstepConfig)

    def __post_init__(self) -> None:
        if len(self.start_position_m) != 3:
            raise ValueError(f"start_position_m needs 3 values, got {self.start_position_m}")

    def steps_per(self, rate_hz: float, what: str) -> int:
        """Physics steps per period of `rate_hz`; ValueError when it does not divide."""
        ratio = self.physics_rate_hz / rate_hz
        steps = round(ratio)
        if steps < 1 or not math.isclose(ratio, steps, rel_tol=0.0, abs_tol=1e-6):
            raise ValueError(f"{what} {rate_hz:g} Hz does not divide physics_rate_hz "
                             f"{self.physics_rate_hz:g} Hz")
        return steps
