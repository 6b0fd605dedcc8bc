"""The simulator core: vehicle + onboard FC + world + radio receivers + Vicon + camera.

`Simulation.step()` advances one physics step. At the control rate it drains the radio
sockets (DSM2, MAVLink), checks contacts and runs the flight controller; at the Vicon rate
it captures a mocap frame and it sends every frame whose latency has elapsed; at the ground
truth rate it reports the true state; at the camera rate it asks the renderer process for a
frame. Everything is in simulated time (starting at 0, never reset), so with the same seed
and the same inputs at the same simulated times the trajectory is the same.
`Pacer` holds the loop to `real_time_factor` against the wall clock.
"""

from __future__ import annotations

import math
import socket
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uav_corridor.common.platform import Platform, load_platform
from uav_corridor.sim.camera import CameraError, CameraFrame, CameraLink
from uav_corridor.sim.config import SimConfig
from uav_corridor.sim.fastmath import Quat, Vec3, mat_t_vec, quat_from_euler_zyx, quat_to_matrix
from uav_corridor.sim.flight_controller import ControllerState, FlightController
from uav_corridor.sim.mavlink_vehicle import MAV_TYPES, MavlinkVehicle, VehicleStatus
from uav_corridor.sim.mixer import Mixer, rotor_layout
from uav_corridor.sim.physics import PhysicsWorld
from uav_corridor.sim.radio import DsmReceiver, UdpEndpoint
from uav_corridor.sim.types import ContactEvent, GroundTruth
from uav_corridor.sim.vehicle import RotorSet
from uav_corridor.sim.vicon_sender import ViconEmitter
from uav_corridor.sim.world import FLOOR_KINDS, WorldSpec, build_world_spec, capture_volume

#: below this speed a vehicle touching the floor counts as landed
LANDED_SPEED_M_S = 0.2


@dataclass(frozen=True)
class StepOutput:
    """What one step produced besides advancing time (None fields: nothing this step)."""

    stamp_s: float
    ground_truth: GroundTruth | None
    contacts: tuple[ContactEvent, ...]
    frame: CameraFrame | None


def resolve_platform(config: SimConfig) -> Platform:
    platform = load_platform(config.platform)
    return platform.with_frame(config.frame) if config.frame else platform


class Simulation:
    """One simulated vehicle in the corridor world, behind real sockets."""

    def __init__(self, config: SimConfig, camera: bool | None = None) -> None:
        self.config = config
        self.platform = resolve_platform(config)
        self.dt_s = 1.0 / config.physics_rate_hz
        self._control_steps = config.steps_per(config.control_rate_hz, "control_rate_hz")
        self._vicon_steps = config.steps_per(config.vicon.rate_hz, "vicon.rate_hz")
        self._truth_steps = config.steps_per(config.ground_truth_rate_hz,
                                             "ground_truth_rate_hz")
        self.clock_steps = config.steps_per(config.clock_rate_hz, "clock_rate_hz")
        self._heartbeat_steps = config.steps_per(config.radio.heartbeat_rate_hz,
                                                 "radio.heartbeat_rate_hz")
        self._attitude_steps = config.steps_per(config.radio.attitude_rate_hz,
                                                "radio.attitude_rate_hz")
        self.corridor = config.corridor.geometry()
        self.world: WorldSpec = build_world_spec(self.corridor, config.room, config.decor)
        rotors = rotor_layout(self.platform.frame, self.platform.arm_length_m)
        mixer = Mixer(rotors, self.platform.torque_coefficient_n_m_s2
                      / self.platform.thrust_coefficient_n_s2)
        self.fc = FlightController(self.platform, mixer, config.fc,
                                   self._control_steps * self.dt_s)
        self.rotors = RotorSet(self.platform, rotors, self.dt_s)
        self._resources: list[Callable[[], None]] = []
        try:
            self._open(config, camera)
        except BaseException:
            self.close()
            raise
        self.step_index = 0
        self.resets = -1
        self.reset()

    def _open(self, config: SimConfig, camera: bool | None) -> None:
        self.physics = PhysicsWorld(self.world, self.platform, self.dt_s)
        self._resources.append(self.physics.close)
        radio = config.radio
        sticks = radio.sticks
        self.dsm = DsmReceiver(sticks, radio.dsm_firmware, radio.allowed_senders)
        self.mavlink = MavlinkVehicle(sticks, radio.mavlink_system_id,
                                      radio.mavlink_component_id,
                                      MAV_TYPES[self.platform.frame], radio.allowed_senders,
                                      radio.mavlink_max_datagram_bytes,
                                      refuse_arms=config.fc.refuse_arm_requests)
        self.dsm_endpoint = UdpEndpoint(radio.bind_address, radio.dsm2_port)
        self._resources.append(self.dsm_endpoint.close)
        self.mavlink_endpoint = UdpEndpoint(radio.bind_address, radio.mavlink_port)
        self._resources.append(self.mavlink_endpoint.close)
        volume = capture_volume(config.room, self.corridor)
        self.vicon = ViconEmitter(config.vicon, self._rng("vicon"),
                                  None if volume is None else volume.contains)
        self._vicon_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._resources.append(self._vicon_sock.close)
        self._vicon_addr = (config.vicon.host, config.vicon.port)
        # connect(): the kernel binds the socket to the one address that routes to the
        # receiver (127.0.0.1 for loopback), never to every interface, and drops replies
        # from anyone else
        self._vicon_sock.connect(self._vicon_addr)
        use_camera = config.camera.enabled if camera is None else camera
        self.camera: CameraLink | None = None
        self.camera_error = ""
        if use_camera:
            self.camera = CameraLink(config.camera, self.world)
            self._resources.append(self.camera.close)

    def _rng(self, stream: str) -> np.random.Generator:
        """An independent, repeatable random stream per consumer, from `seed`."""
        return np.random.default_rng([self.config.seed, zlib.crc32(stream.encode())])

    # --- lifecycle -------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return self.step_index * self.dt_s

    def reset(self) -> None:
        """Vehicle back to its start pose, at rest, disarmed; random streams re-seeded."""
        c = self.config
        start = list(c.start_position_m)
        floor = self._floor_height(start)
        start[2] = max(start[2], floor + self.physics.rest_height_m)
        self.physics.reset_vehicle(tuple(start), quat_from_euler_zyx(c.start_yaw_rad, 0, 0))
        self.fc.reset()
        self.rotors.reset()
        self.dsm.reset()
        self.mavlink.reset()
        self.vicon.reset(self._rng("vicon"))
        self._contact_seen: dict[int, float] = {}
        self._impact_speed2 = 0.0
        self._rest_contacts()
        self._next_frame_s = self.time_s
        self.resets += 1

    def _floor_height(self, position: list[float]) -> float:
        """Top of the floor under a point (room floor, or the corridor's floor)."""
        if self.corridor.to_corridor(np.asarray(position))[0] > 0:
            return self.corridor.origin_m[2] - self.corridor.half_height_m
        return float(self.config.room.min_m[2])

    def _rest_contacts(self) -> None:
        for contact in self.physics.detect_contacts():
            self._contact_seen[contact.body] = self.time_s

    def close(self) -> None:
        while self._resources:
            self._resources.pop()()

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- stepping --------------------------------------------------------------------------

    def step(self) -> StepOutput | None:
        """One physics step; returns what it produced, or None if only time advanced."""
        k = self.step_index
        t = k * self.dt_s
        pos, quat, vel, ang = self.physics.state()
        rot = quat_to_matrix(quat)
        # fastest speed since the last contact check: the speed a new contact was made at
        self._impact_speed2 = max(self._impact_speed2,
                                  vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2])
        contacts: tuple[ContactEvent, ...] = ()
        if k % self._control_steps == 0:
            contacts = self._control(t, quat, rot, vel, ang)
        self._telemetry(k, t, quat, rot, ang)
        if k % self._vicon_steps == 0 and self.config.vicon.enabled:
            self.vicon.capture(t, pos, quat)
        if t + 1e-9 >= self.vicon.next_send_s:
            for frame in self.vicon.due(t):
                try:
                    self._vicon_sock.send(frame.data)
                except OSError:  # e.g. an unreachable destination: count, keep flying
                    self.vicon.counters["send_errors"] += 1
        truth = None
        if k % self._truth_steps == 0:
            truth = GroundTruth(t, pos, quat, vel, mat_t_vec(rot, ang),
                                tuple(self.rotors.speeds_rad_s), self.fc.armed)
        image = None
        if self.camera is not None:
            try:
                if t >= self._next_frame_s - 1e-9:
                    self._next_frame_s += 1.0 / self.config.camera.rate_hz
                    self.camera.request(t, pos, quat)
                image = self.camera.poll()
            except CameraError as exc:  # the renderer died: fly on without a camera
                self.camera_error = str(exc)
                self.camera.close()
                self.camera = None
        self.physics.step(pos, rot, vel, self.rotors.step())
        self.step_index = k + 1
        if truth is None and not contacts and image is None:
            return None
        return StepOutput(t, truth, contacts, image)

    def run_for(self, duration_s: float) -> list[StepOutput]:
        """Step for `duration_s` of simulated time; the outputs produced meanwhile."""
        out = []
        for _ in range(round(duration_s / self.dt_s)):
            result = self.step()
            if result is not None:
                out.append(result)
        return out

    def _control(self, t: float, quat: Quat, rot: tuple[float, ...], vel: Vec3,
                 ang: Vec3) -> tuple[ContactEvent, ...]:
        events, landed = self._contacts(t, vel)
        self._poll_radio(t, landed)
        body_rates = mat_t_vec(rot, ang)
        self.rotors.command(self.fc.update(t, quat, body_rates, landed))
        return events

    def _telemetry(self, k: int, t: float, quat: Quat, rot: tuple[float, ...],
                   ang: Vec3) -> None:
        """HEARTBEAT and ATTITUDE to the MAVLink ground station, once one has spoken."""
        station = self.mavlink.ground_station
        heartbeat, attitude = k % self._heartbeat_steps == 0, k % self._attitude_steps == 0
        if station is None or not (heartbeat or attitude):
            return
        status = VehicleStatus(t, quat, mat_t_vec(rot, ang), self.fc.armed, self.fc.failsafe)
        if heartbeat:
            self.mavlink_endpoint.send(self.mavlink.heartbeat(status), station)
        if attitude:
            self.mavlink_endpoint.send(self.mavlink.attitude(status), station)

    def _poll_radio(self, t: float, landed: bool) -> None:
        ready = UdpEndpoint.readable((self.dsm_endpoint, self.mavlink_endpoint))
        if self.dsm_endpoint in ready:
            for data, addr in self.dsm_endpoint.drain():
                radio = self.dsm.feed(data, addr[0], t)
                if radio is not None:
                    self.fc.receive(radio)
        if self.mavlink_endpoint in ready:
            for data, addr in self.mavlink_endpoint.drain():
                for radio in self.mavlink.feed(data, addr, t, landed):
                    self.fc.receive(radio)
        while self.mavlink.replies and self.mavlink.ground_station is not None:
            self.mavlink_endpoint.send(self.mavlink.replies.pop(0), self.mavlink.ground_station)

    def _contacts(self, t: float, vel: Vec3) -> tuple[tuple[ContactEvent, ...], bool]:
        speed = math.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)
        impact = math.sqrt(self._impact_speed2)
        self._impact_speed2 = speed * speed
        events = []
        landed = False
        debounce = self.config.contact_debounce_s
        for contact in self.physics.contacts():
            last = self._contact_seen.get(contact.body)
            self._contact_seen[contact.body] = t
            if contact.box.kind in FLOOR_KINDS and speed < LANDED_SPEED_M_S:
                landed = True
            if last is not None and t - last <= debounce + 1e-9:
                continue
            events.append(ContactEvent(t, contact.box.name, contact.box.kind,
                                       contact.position_m, impact, contact.normal_force_n,
                                       impact >= self.config.crash_speed_m_s))
        return tuple(events), landed

    # --- introspection ---------------------------------------------------------------------

    def controller_state(self) -> ControllerState:
        return self.fc.state(self.time_s)

    def counters(self) -> dict[str, int]:
        """Every counter of the receivers, the Vicon stream and the camera, prefixed."""
        out = {f"dsm2 {k}": v for k, v in self.dsm.counters.items()}
        out.update({f"mavlink {k}": v for k, v in self.mavlink.counters.items()})
        out.update({f"vicon {k}": v for k, v in self.vicon.counters.items()})
        if self.camera is not None:
            out.update({f"camera {k}": v for k, v in self.camera.counters.items()})
        out["arms"] = self.fc.arm_count
        out["failsafes"] = self.fc.failsafe_count
        return out


class Pacer:
    """Holds a loop to `real_time_factor` simulated seconds per wall second (0 = no pacing).

    The loop may run up to `min_sleep_s` ahead of the wall clock before it sleeps: what it
    sends (/clock, Vicon frames) leaves that early at most. 0.5 ms keeps /clock within
    half a millisecond of its wall time (the free-running ground station's timers tick on
    it: with 2 ms, their period jitter had a p50 of 1 ms) for about one wake-up per
    physics step; falling more than `max_lag_s` behind re-anchors instead of bursting to
    catch up.
    """

    def __init__(self, real_time_factor: float, max_lag_s: float = 0.2,
                 min_sleep_s: float = 0.0005, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.rtf = real_time_factor
        self.max_lag_s = max_lag_s
        self.min_sleep_s = min_sleep_s
        self._clock, self._sleep = clock, sleep
        self._anchor: tuple[float, float] | None = None

    def reset(self) -> None:
        """Forget the anchor (after another pacer or a lockstep held the loop)."""
        self._anchor = None

    def wait(self, sim_time_s: float) -> None:
        if self.rtf <= 0:
            return
        now = self._clock()
        if self._anchor is None:
            self._anchor = (now, sim_time_s)
            return
        wall0, sim0 = self._anchor
        delay = wall0 + (sim_time_s - sim0) / self.rtf - now
        if delay >= self.min_sleep_s:
            self._sleep(delay)
        elif delay < -self.max_lag_s:
            self._anchor = (now, sim_time_s)


class Lockstep:
    """Decides whether physics must wait for the ground station (see LockstepConfig).

    Engaged from the first command on; disengaged while no new command has come for
    `wall_timeout_s` of wall time (then the caller paces to real time at least).
    """

    def __init__(self, max_lead_s: float, wall_timeout_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.max_lead_s = max_lead_s
        self.wall_timeout_s = wall_timeout_s
        self._clock = clock
        self._stamp_s: float | None = None
        self._wall_s = 0.0
        self.waits = 0
        self.creeps = 0
        self.timeouts = 0
        self._timed_out = False
        self._news = threading.Condition()

    def note_command(self, stamp_s: float) -> None:
        if self._stamp_s is None or stamp_s > self._stamp_s:
            with self._news:
                self._stamp_s = stamp_s
                self._wall_s = self._clock()
                self._timed_out = False
                self._news.notify_all()

    def wait_for_news(self, timeout_s: float) -> None:
        """Block until a newer command arrives (or `timeout_s`): no busy polling."""
        with self._news:
            self._news.wait(timeout_s)

    def reset(self) -> None:
        self._stamp_s = None

    def engaged(self) -> bool:
        if self._stamp_s is None:
            return False
        if self._clock() - self._wall_s > self.wall_timeout_s:
            if not self._timed_out:
                self._timed_out = True
                self.timeouts += 1
            return False
        return True

    def must_wait(self, sim_time_s: float) -> bool:
        """True while physics at `sim_time_s` is too far ahead of the newest command."""
        if not self.engaged():
            return False
        assert self._stamp_s is not None
        return sim_time_s - self._stamp_s > self.max_lead_s
