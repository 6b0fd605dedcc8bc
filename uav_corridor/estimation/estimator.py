"""The velocity estimator: mocap poses (and optionally vision offsets and the command) in,
position/velocity estimates out, robust to what a real stream delivers.

One `VelocityEstimator` wraps a backend (`KalmanBackend` or `ObserverBackend`) and does the
bookkeeping both need: the true dt from the stamps, duplicates and reordering (dropped),
time going backwards by more than `backwards_reset_s` (a bag loop or a sim reset: restart),
gaps longer than `max_gap_s` (restart at the next pose), innovations beyond `jump_gate_m`
(dropped; `max_rejections` in a row mean the body really is there: restart at it), NaN/inf
(InvalidMeasurementError), the known input (the commanded acceleration, piecewise constant
between commands) and the vision corridor offsets as a lateral/vertical position measurement.
All positions are those of base_link: the tracked object's pose is moved to it by the
`body` offset first. Frames: world = REP-103 ENU; base_link = FLU.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.corridor import CorridorParams
from uav_corridor.common.measurements import (
    CorridorOffsetMeasurement,
    PoseMeasurement,
    StateEstimate,
)
from uav_corridor.estimation.kalman import KalmanBackend, KalmanConfig
from uav_corridor.estimation.known_input import (
    CommandHistory,
    KnownInputConfig,
    acceleration_from_attitude,
    commanded_acceleration,
)
from uav_corridor.estimation.observer import ObserverBackend, ObserverConfig
from uav_corridor.estimation.types import (
    EstimatorConfigError,
    Event,
    InvalidMeasurementError,
    Step,
)
from uav_corridor.util.config import param


@dataclass(frozen=True)
class VisionFusionConfig:
    enabled: bool = param(False, "fuse the vision corridor offsets as a lateral/vertical "
                                 "position measurement (kalman only)")
    offset_noise: float = param(0.05, "noise of y_r and z_r, 1 sigma, as a fraction of the "
                                      "half width / half height", min=1e-4, max=1.0)
    gate_m: float = param(0.5, "offsets further than this from the estimate are rejected",
                          min=0.01, max=10.0, unit="m")
    max_age_s: float = param(0.3, "offsets older than this behind the estimate are dropped",
                             min=0.0, max=5.0, unit="s")
    mocap_timeout_s: float = param(
        0.05, "without a pose for this long, offsets advance the estimate's time themselves",
        min=0.001, max=5.0, unit="s")
    corridor: CorridorParams = field(default_factory=CorridorParams)


@dataclass(frozen=True)
class BodyOffsetConfig:
    """base_link relative to the tracked mocap object (identity when they coincide)."""

    translation_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "position of base_link's origin in the tracked object's frame",
        unit="m")
    rotation_xyzw: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 1.0), "orientation of base_link in the tracked object's frame")

    def __post_init__(self) -> None:
        if len(self.translation_m) != 3 or len(self.rotation_xyzw) != 4:
            raise EstimatorConfigError("body translation_m needs 3 values, rotation_xyzw 4")
        if not math.isclose(float(np.linalg.norm(self.rotation_xyzw)), 1.0, abs_tol=1e-3):
            raise EstimatorConfigError("body rotation_xyzw must be a unit quaternion")

    @property
    def identity(self) -> bool:
        return not any(self.translation_m) and tuple(self.rotation_xyzw) == (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class EstimatorConfig:
    method: str = param("kalman", "estimator: kalman (filterpy) or observer (Luenberger)",
                        choices=("kalman", "observer"))
    max_gap_s: float = param(0.5, "predict through gaps up to this; longer: re-initialise",
                             min=0.001, max=10.0, unit="s")
    backwards_reset_s: float = param(
        0.1, "a stamp this much older than the last one means time restarted (reset); "
             "less is dropped as out of order", min=0.0, max=1e6, unit="s")
    jump_gate_m: float = param(0.3, "poses further than this from the prediction are rejected",
                               min=0.001, max=100.0, unit="m")
    max_rejections: int = param(5, "this many rejected poses in a row re-initialise at the "
                                   "next one", min=1, max=1000)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    command: KnownInputConfig = field(default_factory=KnownInputConfig)
    vision: VisionFusionConfig = field(default_factory=VisionFusionConfig)
    body: BodyOffsetConfig = field(default_factory=BodyOffsetConfig)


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
        self.commands = CommandHistory(self.config.command)
        corridor = self.config.vision.corridor.geometry()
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
            KalmanBackend(self.config.kalman) if self.config.method == "kalman"
            else ObserverBackend(self.config.observer))
        self._t_s: float | None = None
        self._t_pose_s: float | None = None
        self._orientation = np.array([0.0, 0.0, 0.0, 1.0])
        self._yaw_rad = 0.0
        self._rejections = 0
        self._last_input: np.ndarray | None = None

    @property
    def initialised(self) -> bool:
        return self._t_s is not None

    @property
    def input_active(self) -> bool:
        """Whether the last prediction used the command input."""
        return self._last_input is not None

    def estimate(self) -> StateEstimate:
        if self._t_s is None:
            raise EstimatorConfigError("no estimate before the first pose")
        b = self.backend
        accel = b.acceleration_state()
        if self._last_input is not None:
            accel = self._last_input + (0.0 if accel is None else accel)
        return StateEstimate(self._t_s, b.position(), b.velocity(), self._orientation.copy(),
                             b.position_cov(), b.velocity_cov(), accel)

    def predicted(self, stamp_s: float) -> StateEstimate | None:
        """The estimate predicted forward to `stamp_s` (with the command input when on),
        without changing the filter: for riding through a short drop-out of the poses.
        None before the first pose, for a stamp not after the estimate's, or more than
        `max_gap_s` after it (the next pose will re-initialise then)."""
        if self._t_s is None or not self._t_s < stamp_s <= self._t_s + self.config.max_gap_s:
            return None
        saved = self.backend, self._t_s, self._last_input
        self.backend = copy.deepcopy(self.backend)
        try:
            self._predict_to(stamp_s)
            return self.estimate()
        finally:
            self.backend, self._t_s, self._last_input = saved

    # --- inputs ------------------------------------------------------------------------------

    def add_command(self, cmd: AttitudeThrustCommand, receive_s: float) -> None:
        """A command received at `receive_s` (same clock as the pose stamps)."""
        self.commands.add(cmd, receive_s)

    def add_pose(self, m: PoseMeasurement) -> Step:
        stamp, position, quat = _checked_pose(m)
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
        self._predict_to(stamp)
        if np.linalg.norm(position - self.backend.predicted_position()) > self.config.jump_gate_m:
            self._rejections += 1
            if self._rejections >= self.config.max_rejections:
                return self._initialise(stamp, position, quat, Event.REINITIALISED_JUMP)
            return Step(Event.REJECTED_JUMP)
        self._rejections = 0
        self.backend.update_position(position)
        self._set_orientation(quat)
        self._t_pose_s = stamp
        return Step(Event.UPDATED, self.estimate())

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

    # --- internals ---------------------------------------------------------------------------

    def _to_body(self, position: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self._body_q is None:
            return position, quat
        world_from_object = Rotation.from_quat(quat)
        return (position + world_from_object.apply(self._body_t),
                (world_from_object * self._body_q).as_quat())

    def _set_orientation(self, quat: np.ndarray) -> None:
        self._orientation = quat
        x, y, z, w = quat
        self._yaw_rad = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def _initialise(self, stamp: float, position: np.ndarray, quat: np.ndarray,
                    event: Event) -> Step:
        self.backend.initialise(position)
        self._t_s = self._t_pose_s = stamp
        self._rejections = 0
        self._last_input = None
        self._set_orientation(quat)
        return Step(event, self.estimate())

    def _predict_to(self, stamp: float) -> None:
        assert self._t_s is not None
        segments = [(duration, None if cmd is None else self._input_accel(cmd))
                    for duration, cmd in self.commands.segments(self._t_s, stamp)]
        self.backend.predict(stamp - self._t_s, segments)
        self._last_input = segments[-1][1] if segments else None
        self._t_s = stamp

    def _input_accel(self, cmd: AttitudeThrustCommand) -> np.ndarray:
        c = self.config.command
        if c.attitude_source == "mocap":
            return acceleration_from_attitude(self._orientation, cmd.thrust,
                                              c.max_thrust_accel_m_s2, c.gravity_m_s2)
        return commanded_acceleration(cmd, self._yaw_rad, c.max_thrust_accel_m_s2,
                                      c.gravity_m_s2)
