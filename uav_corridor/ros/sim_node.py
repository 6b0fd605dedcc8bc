"""sim_node: the vehicle, its onboard FC and camera, the MOCA room's Vicon and the corridor.

Everything between the sim and the ground station crosses a real wire (`uav_corridor.sim`):
Vicon UDP object stream out, DSM2 and MAVLink UDP in, MJPEG-over-HTTP video out. On the ROS
side it publishes /clock (every node runs with use_sim_time), /sim/ground_truth
(nav_msgs/Odometry, world -> base_link), /sim/contact (one PointStamped per new contact),
optionally /sim/camera/image_raw + camera_info, /diagnostics, and serves /sim/reset.
The simulation runs in its own thread, paced to `real_time_factor`.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, Joy
from std_srvs.srv import Trigger

from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.image import array_to_image, model_to_camera_info
from uav_corridor.ros.conversions.odometry import ground_truth_to_odometry
from uav_corridor.ros.conversions.sim import contact_to_point
from uav_corridor.ros.conversions.stamps import s_to_stamp, stamp_to_s
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.sim.config import SimConfig
from uav_corridor.sim.simulation import Lockstep, Pacer, Simulation, StepOutput
from uav_corridor.util.health import Level

CAMERA_FRAME = "camera_optical_frame"


class SimNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("sim_node", **node_kwargs)
        self.config = declare_config(self, SimConfig)
        self.sim = Simulation(self.config)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self._truth_pub = self.create_publisher(Odometry, topics.SIM_GROUND_TRUTH, qos.STATE)
        self._contact_pub = self.create_publisher(PointStamped, topics.SIM_CONTACT, qos.STATE)
        self._image_pub = self._info_pub = None
        if self.sim.camera is not None and self.config.camera.publish_images:
            self._image_pub = self.create_publisher(Image, topics.SIM_CAMERA_IMAGE,
                                                    qos.SENSOR_DATA)
            self._info_pub = self.create_publisher(CameraInfo, topics.SIM_CAMERA_INFO,
                                                   qos.SENSOR_DATA)
        self.create_service(Trigger, topics.SRV_SIM_RESET, self._on_reset)
        self._lock = threading.Lock()
        lock = self.config.lockstep
        self.lockstep = Lockstep(lock.max_lead_s, lock.wall_timeout_s) if lock.enabled else None
        if self.lockstep is not None:  # for its timing only: the command comes by radio
            self.create_subscription(Joy, lock.command_topic, self._on_command, qos.COMMAND)
        self._stop = threading.Event()
        self._error, self._camera_reported, self._truth = "", False, None  # newest truth
        self._rtf = (time.monotonic(), 0.0, 0.0)  # (wall, sim, measured factor)
        self._thread = threading.Thread(target=self._run, name="sim-loop", daemon=True)
        self._log_endpoints()
        self._thread.start()

    def _log_endpoints(self) -> None:
        c, sim = self.config, self.sim
        video = sim.camera.url if sim.camera is not None else "off"
        self.get_logger().info(
            f"{sim.platform.name} ({sim.platform.frame}, hover thrust "
            f"{sim.platform.hover_thrust_fraction:.3f}); DSM2 on udp "
            f"{c.radio.bind_address}:{sim.dsm_endpoint.port}, MAVLink on udp "
            f"{c.radio.bind_address}:{sim.mavlink_endpoint.port}; Vicon to "
            f"{c.vicon.host}:{c.vicon.port}; video {video}")

    # --- the simulation thread -------------------------------------------------------------

    def _on_command(self, msg: Joy) -> None:
        self.lockstep.note_command(stamp_to_s(msg.header.stamp))

    def _wait_for_ground_station(self, t: float) -> bool:
        """Lockstep: while physics is ahead of the commands, let it only creep (one step per
        dt / creep_real_time_factor of wall time) until a newer command arrives. It never
        stops outright: the controller ticks on /clock and needs time to move to answer."""
        deadline = time.monotonic() + self.sim.dt_s / self.config.lockstep.creep_real_time_factor
        waited = False
        while self.lockstep.must_wait(t) and not self._stop.is_set():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.lockstep.creeps += 1
                break
            waited = True
            self.lockstep.wait_for_news(remaining)
        if waited:
            self.lockstep.waits += 1
        return waited

    def _run(self) -> None:
        rtf = self.config.real_time_factor
        pacer = Pacer(rtf)
        free_pacer = Pacer(max(rtf, 1.0))  # lockstep disengaged: never faster than real time
        clock_steps = self.sim.clock_steps
        was_free = False
        try:
            while not self._stop.is_set():
                if self.lockstep is not None:
                    self._wait_for_ground_station(self.sim.time_s)
                with self._lock:
                    out = self.sim.step()
                    t, k = self.sim.time_s, self.sim.step_index
                if k % clock_steps == 0:
                    self._clock_pub.publish(Clock(clock=s_to_stamp(t)))
                if out is not None:
                    self._publish(out)
                if self.sim.camera_error and not self._camera_reported:
                    self._camera_reported = True
                    self.get_logger().error(f"camera stopped: {self.sim.camera_error}")
                free = self.lockstep is not None and not self.lockstep.engaged()
                if free != was_free:
                    (free_pacer if free else pacer).reset()
                    was_free = free
                (free_pacer if free else pacer).wait(t)
        except (OSError, RuntimeError, ValueError) as exc:
            self._error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"simulation stopped: {self._error}")

    def _publish(self, out: StepOutput) -> None:
        if out.ground_truth is not None:
            self._truth_pub.publish(ground_truth_to_odometry(out.ground_truth))
            self._truth = out.ground_truth
        for event in out.contacts:
            self._contact_pub.publish(contact_to_point(event))
            what = "crash into" if event.crash else "contact with"
            self.get_logger().warn(f"{what} {event.body} at {event.speed_m_s:.2f} m/s",
                                   throttle_duration_sec=1.0)
            self.diagnostics.health.count("crashes" if event.crash else "contacts")
        if out.frame is not None and out.frame.image is not None and self._image_pub:
            stamp = s_to_stamp(out.frame.stamp_s)
            self._image_pub.publish(array_to_image(out.frame.image, "bgr8", stamp,
                                                   CAMERA_FRAME))
            self._info_pub.publish(model_to_camera_info(self.sim.camera.model, stamp,
                                                        CAMERA_FRAME))

    # --- service and diagnostics -----------------------------------------------------------

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        with self._lock:
            self.sim.reset()
        response.success = True
        response.message = f"vehicle reset to {tuple(self.config.start_position_m)}"
        return response

    def _status(self, _now_s: float) -> tuple[Level, str, dict[str, str]]:
        wall, sim_t = time.monotonic(), self.sim.time_s
        wall0, sim0, rtf = self._rtf
        if wall - wall0 > 0.5:
            rtf = (sim_t - sim0) / (wall - wall0)
            self._rtf = (wall, sim_t, rtf)
        with self._lock:  # the simulation thread updates these
            state = self.sim.controller_state()
            counters = self.sim.counters()
            camera = self.sim.camera
            times = sorted(camera.render_times_s) if camera is not None else []
        extra = {key: str(value) for key, value in counters.items()}
        if self.lockstep is not None:
            extra.update({"lockstep waits": str(self.lockstep.waits),
                          "lockstep creep steps": str(self.lockstep.creeps),
                          "lockstep timeouts": str(self.lockstep.timeouts),
                          "lockstep engaged": str(self.lockstep.engaged())})
        if self._truth is not None:  # the demo's status line reads it here, not at 100 Hz
            extra["position (m)"] = " ".join(f"{v:.3f}" for v in self._truth.position_m)
        extra.update({"sim time (s)": f"{sim_t:.3f}", "real-time factor": f"{rtf:.2f}",
                      "armed": str(state.armed), "failsafe": str(state.failsafe),
                      "radio link": state.source if state.link else "none"})
        if times:
            extra["render time p50 (ms)"] = f"{1e3 * times[len(times) // 2]:.1f}"
        if self._error:
            return Level.ERROR, self._error, extra
        if self.sim.camera_error:
            return Level.WARN, f"camera stopped: {self.sim.camera_error}", extra
        if state.failsafe:
            return Level.WARN, "radio failsafe", extra
        return Level.OK, "running", extra

    def destroy_node(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(5.0)
        self.sim.close()
        super().destroy_node()


CONFIG = SimConfig
NODE = SimNode


def main(args: list[str] | None = None) -> int:
    return run_node(SimNode, args)
