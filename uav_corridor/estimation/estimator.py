"""The velocity estimator: mocap poses (and optionally vision offsets and the command) in,
position/velocity estimates out, robust to what a real stream delivers.

One `VelocityEstimator` wraps a backend (`KalmanBackend` or `ObserverBackend`) and does the
bookkeeping both need: the true dt from the stamps, duplicates and reordering (dropped),
time going backwards by more than `backwards_reset_s` (a bag loop or a sim reset: restart),
gaps longer than `max_gap_s` (restart at the next pose), innovations beyond `jump_gate_m`
(dropped; `max_rejections` in a row mean the body really is there: restart at it), NaN/inf
(InvalidMeasurementError), the known input (the commanded acceleration, piecewise constant
between commands) and the vision: the corridor offsets as a lateral/vertical position
measurement (`vision.input: offsets`), or the camera's corridor pose (`odometry`: lateral and
vertical position, the visual odometry's distance along the corridor, the yaw; see
`vision_fusion`), with a heading filter (`heading`) fed by the mocap and vision yaw and the
commanded yaw rate. Poses coming back after the vision alone flew the vehicle are blended
in (`reacquire`) rather than snapping the estimate onto them.
All positions are those of base_link: the tracked object's pose is moved to it by the
`body` offset first. Frames: world = REP-103 ENU; base_link = FLU.
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.measurements import (
    CorridorOdometryMeasurement,
    CorridorOffsetMeasurement,
    PoseMeasurement,
    StateEstimate,
)
from uav_corridor.estimation.config import (  # noqa: F401 - re-exported
    BodyOffsetConfig,
    EstimatorConfig,
    ReacquireConfig,
    VisionFusionConfig,
)
from uav_corridor.estimation.heading import HeadingFilter
from uav_corridor.estimation.kalman import KalmanBackend
from uav_corridor.estimation.known_input import (
    CommandHistory,
    acceleration_from_attitude,
    commanded_acceleration,
)
from uav_corridor.estimation.observer import ObserverBackend
from uav_corridor.estimation.types import (
    EstimatorConfigError,
    Event,
    InvalidMeasurementError,
    Step,
)
from uav_corridor.estimation.vision_fusion import OdometryFusion


def _checked_pose(m: PoseMeasurement) -> tuple[float, np.ndarray, np.ndarray]:
    position = np.asarray(m.position_m, float).reshape(3)
    quat = np.asarray(m.orientation_xyzw, float).reshape(4)
    if not (math.isfinite(m.stamp_s) and np.all(np.isfinite(position))
            and np.all(np.isfinite(quat))):
        raise InvalidMeasurementError(f"non-finite pose at stamp {m.stamp_s}")
    norm = float(np.linalg.norm(quat))
    if norm < 0.5:
        raise InvalidMeasurementError(f"orientation quaternion of norm {norm:.3f}")
    return float(m.stamp_s), position, quat / norm


class VelocityEstimator:
    """Feed poses (`add_pose`), commands (`add_command`) and corridor offsets
    (`add_corridor_offset`) in any mix; each measurement returns a `Step`."""

    def __init__(self, config: EstimatorConfig | None = None) -> None:
        self.config = config or EstimatorConfig()
        if self.config.vision.enabled and self.config.method != "kalman":
            raise EstimatorConfigError("vision fusion needs method kalman (the observer has "
                                       "no measurement covariance to weigh it)")
        self.commands = CommandHistory(self.config.command, max_len=1024)
        corridor = self.config.vision.corridor.geometry()
        self.fusion = OdometryFusion(self.config.vision.odometry, corridor) \
            if self.config.vision.enabled and self.config.vision.input == "odometry" else None
        self._vision_rows = corridor.world_from_corridor()[:, 1:3].T  # corridor y, z in world
        self._vision_origin = self._vision_rows @ np.asarray(corridor.origin_m, float)
        self._vision_scale = np.array([corridor.half_width_m, corridor.half_height_m])
        body = self.config.body
        self._body_t = np.asarray(body.translation_m, float)
        self._body_q = None if body.identity else Rotation.from_quat(body.rotation_xyzw)
        self.reset()

    # --- state -------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget everything (the next pose initialises)."""
        self.backend: KalmanBackend | ObserverBackend = (
            KalmanBackend(self.config.kalman, 1 if self.fusion else 0)
            if self.config.method == "kalman" else ObserverBackend(self.config.observer))
        self.heading = HeadingFilter(self.config.heading)
        if self.fusion is not None:
            self.fusion.reset()
        self._t_s: float | None = None
        self._t_pose_s: float | None = None
        self._t_vision_s: float | None = None
        self._pose_arrival_s: float | None = None
        self._orientation = np.array([0.0, 0.0, 0.0, 1.0])
        self._yaw_rad = 0.0
        self._rejections = 0
        self._last_input: np.ndarray | None = None
        self._yaw_rate = 0.0  # the commanded yaw rate of the last prediction
        self._blend: tuple[float, float, float] | None = None  # (t0, position var, yaw var)

    @property
    def initialised(self) -> bool:
        return self._t_s is not None

    @property
    def input_active(self) -> bool:
        """Whether the last prediction used the command input."""
        return self._last_input is not None

    def mode(self, now_s: float | None = None) -> str:
        """What holds the position at `now_s` (the clock of the `arrival_s` given with the
        measurements; default: the estimate's time): "mocap" (a pose arrived within
        `vision.mocap_timeout_s`), "vision" (the camera alone) or "" (nothing yet)."""
        if self._t_s is None:
            return ""
        now = self._t_s if now_s is None else now_s
        if self._pose_arrival_s is not None and now - self._pose_arrival_s <= \
                self.config.vision.mocap_timeout_s:
            return "mocap"
        return "vision" if self._t_vision_s is not None else ""

    def estimate(self) -> StateEstimate:
        if self._t_s is None:
            raise EstimatorConfigError("no estimate before the first pose")
        b = self.backend
        accel = b.acceleration_state()
        if self._last_input is not None:
            accel = self._last_input + (0.0 if accel is None else accel)
        orientation, orientation_cov = self._orientation.copy(), None
        if self.fusion is not None:
            orientation, orientation_cov = self._fused_orientation()
        return StateEstimate(self._t_s, b.position(), b.velocity(), orientation,
                             b.position_cov(), b.velocity_cov(), accel, orientation_cov)

    def _fused_orientation(self) -> tuple[np.ndarray, np.ndarray]:
        """Roll and pitch of the newest attitude (mocap or vision), the filtered yaw."""
        assert self.fusion is not None
        source = self._orientation
        if self.fusion.attitude_xyzw is not None and (
                self._t_pose_s is None or self.fusion.attitude_stamp_s > self._t_pose_s):
            source = self.fusion.attitude_xyzw
        _yaw, pitch, roll = Rotation.from_quat(source).as_euler("ZYX")
        quat = Rotation.from_euler("ZYX", [self.heading.yaw_rad, pitch, roll]).as_quat()
        attitude_var = self.fusion.attitude_var if source is not self._orientation else \
            self.config.heading.mocap_noise_rad ** 2
        return quat, np.diag([attitude_var, attitude_var, self.heading.variance])

    def predicted(self, stamp_s: float) -> StateEstimate | None:
        """The estimate predicted forward to `stamp_s` (with the command input when on),
        without changing the filter: for riding through a short drop-out of the poses.
        None before the first pose, for a stamp not after the estimate's, or more than
        `max_gap_s` after it (the next pose will re-initialise then)."""
        if self._t_s is None or not self._t_s < stamp_s <= self._t_s + self.config.max_gap_s:
            return None
        kf = self.backend.kf if isinstance(self.backend, KalmanBackend) else None
        saved = (self._t_s, self._last_input, self._yaw_rate, self.heading.kf.x.copy(),
                 self.heading.kf.P.copy())
        backend = None
        if kf is not None:
            arrays = kf.x.copy(), kf.P.copy()
        else:
            backend, self.backend = self.backend, copy.deepcopy(self.backend)
        try:
            self._predict_to(stamp_s)
            return self.estimate()
        finally:
            self._t_s, self._last_input, self._yaw_rate = saved[:3]
            self.heading.kf.x, self.heading.kf.P = saved[3], saved[4]
            if kf is not None:
                kf.x, kf.P = arrays
            else:
                self.backend = backend  # type: ignore[assignment]

    # --- inputs ------------------------------------------------------------------------------

    def add_command(self, cmd: AttitudeThrustCommand, receive_s: float) -> None:
        """A command received at `receive_s` (same clock as the pose stamps)."""
        self.commands.add(cmd, receive_s)

    def add_pose(self, m: PoseMeasurement, arrival_s: float | None = None) -> Step:
        """A pose; `arrival_s`: when it arrived (a clock that may differ from the stamps':
        the node's), which decides when the vision takes over (default: its stamp)."""
        stamp, position, quat = _checked_pose(m)
        self._pose_arrival_s = stamp if arrival_s is None else arrival_s
        position, quat = self._to_body(position, quat)
        if self._t_s is None:
            return self._initialise(stamp, position, quat, Event.INITIALISED)
        dt = stamp - self._t_s
        if dt == 0.0:
            return Step(Event.DUPLICATE)
        if dt < 0.0:
            if -dt < self.config.backwards_reset_s:
                return Step(Event.OUT_OF_ORDER)
            self.commands.clear()
            return self._initialise(stamp, position, quat, Event.RESET_TIME_BACKWARDS)
        if dt > self.config.max_gap_s:
            return self._initialise(stamp, position, quat, Event.REINITIALISED_GAP)
        reacquired = self._reacquiring(stamp)
        self._predict_to(stamp)
        inflation = self._blend_variance(stamp)
        if self._jumped(position, inflation):
            self._rejections += 1
            if self._rejections >= self.config.max_rejections:
                return self._initialise(stamp, position, quat, Event.REINITIALISED_JUMP)
            return Step(Event.REJECTED_JUMP)
        self._rejections = 0
        if inflation[0] > 0 and isinstance(self.backend, KalmanBackend):
            r = np.eye(3) * (self.config.kalman.position_noise_m ** 2 + inflation[0])
            self.backend.update_h(self.backend.kf.H, position, r)
        else:
            self.backend.update_position(position)
        self._set_orientation(quat, inflation[1])
        self._t_pose_s = stamp
        return Step(Event.UPDATED, self.estimate(), (Event.REACQUIRED,) if reacquired else ())

    def _reacquiring(self, stamp: float) -> bool:
        """A pose after `reacquire.after_s` without one while the vision kept the estimate:
        start blending it in (the error is the variance the vision left)."""
        c = self.config.reacquire
        if self.fusion is None or self._t_pose_s is None or self._t_vision_s is None or \
                stamp - self._t_pose_s < c.after_s or self._t_vision_s <= self._t_pose_s:
            return False
        self._blend = (stamp, self._t_pose_s, 0.0) if c.blend_s > 0 else None
        return True

    def _blend_variance(self, stamp: float) -> tuple[float, float]:
        """Extra variance of the pose's position and yaw while a re-acquisition blends:
        the estimate's own variance x blend_s / dt, so that a pose takes out about
        dt / blend_s of the error (an exponential blend of time constant blend_s)."""
        if self._blend is None or self._t_pose_s is None:
            return 0.0, 0.0
        t0 = self._blend[0]
        tau = self.config.reacquire.blend_s
        if stamp - t0 > 3 * tau:
            self._blend = None
            return 0.0, 0.0
        dt = max(stamp - self._t_pose_s, 1e-3) if stamp > t0 else 0.01
        gain = tau / dt
        position_var = float(np.max(np.linalg.eigvalsh(self.backend.position_cov())))
        return position_var * gain, self.heading.variance * gain

    def _jumped(self, position: np.ndarray, inflation: tuple[float, float]) -> bool:
        """Beyond `jump_gate_m` of the prediction, and (with `gate_sigma`) beyond that many
        sigmas of it."""
        backend = self.backend
        innovation = position - backend.predicted_position()
        if np.linalg.norm(innovation) <= self.config.jump_gate_m:
            return False
        if self.config.gate_sigma <= 0 or not isinstance(backend, KalmanBackend):
            return True
        r = np.eye(3) * (self.config.kalman.position_noise_m ** 2 + inflation[0])
        return backend.mahalanobis2(backend.kf.H, position, r) > \
            self.config.gate_sigma ** 2 * 3

    def add_corridor_offset(self, m: CorridorOffsetMeasurement) -> Step:
        """Fuse vision offsets (y_r, z_r) as the lateral/vertical position in the corridor.

        Applied at the current estimate time when poses are arriving (the image latency is
        small against the lateral dynamics); when no pose came for `mocap_timeout_s`, the
        offsets advance the estimate to their own stamp and the step carries an estimate.
        """
        vision = self.config.vision
        if not vision.enabled:
            raise EstimatorConfigError("vision fusion is disabled (vision.enabled)")
        values = np.array([m.y_r, m.z_r], float)
        if not (math.isfinite(m.stamp_s) and np.all(np.isfinite(values))):
            raise InvalidMeasurementError(f"non-finite corridor offsets at stamp {m.stamp_s}")
        if np.any(np.abs(values) > 2.0):
            raise InvalidMeasurementError(f"corridor offsets {values} outside the corridor")
        if self._t_s is None or m.stamp_s < self._t_s - vision.max_age_s:
            return Step(Event.VISION_STALE)
        advance = (m.stamp_s > self._t_s and self._t_pose_s is not None
                   and m.stamp_s - self._t_pose_s > vision.mocap_timeout_s)
        if advance and m.stamp_s - self._t_s > self.config.max_gap_s:
            return Step(Event.VISION_STALE)  # nothing to predict from: wait for a pose
        z = values * self._vision_scale + self._vision_origin
        backend = self.backend
        assert isinstance(backend, KalmanBackend)
        if advance:
            self._predict_to(m.stamp_s)
        if np.linalg.norm(backend.linear_innovation(self._vision_rows, z)) > vision.gate_m:
            return Step(Event.VISION_REJECTED)
        backend.update_linear(self._vision_rows, z, vision.offset_noise * self._vision_scale)
        return Step(Event.VISION_FUSED, self.estimate() if advance else None)

    def add_vision_odometry(self, m: CorridorOdometryMeasurement,
                            arrival_s: float | None = None) -> Step:
        """Fuse the camera's corridor pose (`vision.input: odometry`): y, z, the distance
        travelled and the yaw (`vision_fusion`). An image older than the estimate (poses are
        arriving) is compared with the state moved back to its stamp; without poses for
        `mocap_timeout_s` it advances the estimate to its own stamp and the step carries an
        estimate to publish."""
        vision = self.config.vision
        if self.fusion is None or not isinstance(self.backend, KalmanBackend):
            raise EstimatorConfigError("vision odometry fusion needs vision.enabled, "
                                       "vision.input odometry and method kalman")
        if not math.isfinite(m.stamp_s):
            raise InvalidMeasurementError("non-finite vision odometry stamp")
        if vision.stamp_delay_s > 0:
            m = dataclasses.replace(m, stamp_s=m.stamp_s - vision.stamp_delay_s)
        if self._t_s is None or m.stamp_s < self._t_s - vision.max_age_s:
            return Step(Event.VISION_STALE)
        advance = m.stamp_s > self._t_s and self.mode(
            m.stamp_s if arrival_s is None else arrival_s) != "mocap"
        if advance and m.stamp_s - self._t_s > self.config.max_gap_s:
            return Step(Event.VISION_STALE)  # nothing to predict from: wait for a pose
        if advance:
            self._predict_to(m.stamp_s)
        lag = self._t_s - m.stamp_s
        events = self.fusion.update(self.backend, self.heading, m, lag, self._last_input,
                                    self._yaw_rate, vision.stamp_jitter_s)
        self._t_vision_s = max(m.stamp_s, self._t_vision_s or -math.inf)
        main = Event.VISION_FUSED if Event.VISION_FUSED in events else events[0]
        return Step(main, self.estimate() if advance else None,
                    tuple(e for e in events if e is not main))

    # --- internals ---------------------------------------------------------------------------

    def _to_body(self, position: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._body_q is None:
            return position, quat
        world_from_object = Rotation.from_quat(quat)
        return (position + world_from_object.apply(self._body_t),
                (world_from_object * self._body_q).as_quat())

    def _set_orientation(self, quat: np.ndarray, extra_yaw_var: float = 0.0) -> None:
        self._orientation = quat
        x, y, z, w = quat
        self._yaw_rad = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        if self.fusion is not None:
            std = math.sqrt(self.config.heading.mocap_noise_rad ** 2 + extra_yaw_var)
            self.heading.update(self._yaw_rad, std)

    def _initialise(self, stamp: float, position: np.ndarray, quat: np.ndarray,
                    event: Event) -> Step:
        self.backend.initialise(position)
        self._t_s = self._t_pose_s = stamp
        self._rejections = 0
        self._last_input = None
        self._blend = None
        if self.fusion is not None:
            self.heading.initialised = False
            self.fusion.reset()
        self._set_orientation(quat)
        return Step(event, self.estimate())

    def _predict_to(self, stamp: float) -> None:
        assert self._t_s is not None
        held = self.commands.segments(self._t_s, stamp)
        if self.fusion is not None:
            rates = [(d, None if cmd is None else cmd.yaw_rate_rad_s) for d, cmd in held]
            self.heading.predict(rates)
            self._yaw_rate = rates[-1][1] or 0.0 if rates else 0.0
        segments = [(duration, None if cmd is None else self._input_accel(cmd))
                    for duration, cmd in held]
        self.backend.predict(stamp - self._t_s, segments)
        self._last_input = segments[-1][1] if segments else None
        self._t_s = stamp

    def _input_accel(self, cmd: AttitudeThrustCommand) -> np.ndarray:
        c = self.config.command
        if c.attitude_source == "mocap":
            return acceleration_from_attitude(self._orientation, cmd.thrust,
                                              c.max_thrust_accel_m_s2, c.gravity_m_s2)
        yaw = self.heading.yaw_rad if self.fusion is not None and self.heading.initialised \
            else self._yaw_rad
        return commanded_acceleration(cmd, yaw, c.max_thrust_accel_m_s2, c.gravity_m_s2)
