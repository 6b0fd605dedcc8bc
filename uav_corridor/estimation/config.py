"""The velocity estimator's configuration (`VelocityEstimator`, the velocity_observer node's
parameters): method, gaps and gates, the Kalman filter and observer, the known input, the
vision, the heading filter, re-acquisition and the body offset."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uav_corridor.common.corridor import CorridorParams
from uav_corridor.estimation.heading import HeadingConfig
from uav_corridor.estimation.kalman import KalmanConfig
from uav_corridor.estimation.known_input import KnownInputConfig
from uav_corridor.estimation.observer import ObserverConfig
from uav_corridor.estimation.types import EstimatorConfigError
from uav_corridor.estimation.vision_fusion import OdometryFusionConfig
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
    stamp_delay_s: float = param(0.0, "the vision's stamps are this much later than the "
                                 "images' capture (a network camera is stamped on reception: "
                                 "the sim's video link about 0.09 s); subtracted", min=0.0,
                                 max=1.0, unit="s")
    stamp_jitter_s: float = param(0.0, "1-sigma uncertainty of the vision's stamps: each "
                                  "measurement's noise grows by the motion in that time "
                                  "(velocity x jitter)", min=0.0, max=1.0, unit="s")
    input: str = param("offsets", "what the vision gives: offsets (/vision/corridor_offset: "
                       "y_r, z_r) or odometry (/vision/odometry: y, z, yaw and the distance "
                       "travelled along the corridor)", choices=("offsets", "odometry"))
    odometry: OdometryFusionConfig = field(default_factory=OdometryFusionConfig)
    corridor: CorridorParams = field(default_factory=CorridorParams)


@dataclass(frozen=True)
class ReacquireConfig:
    """Poses returning after the vision alone flew the vehicle: the along-corridor error the
    vision accumulated is taken out over `blend_s`, not in one pose."""

    after_s: float = param(1.0, "a pose after this long without one, while the vision kept "
                           "the estimate, is a re-acquisition", min=0.01, max=600.0, unit="s")
    blend_s: float = param(1.0, "time constant of the blend: for 3 of them each pose's "
                           "noise is the estimate's variance x blend_s / (time since the last "
                           "pose), so each pose corrects about dt / blend_s of the error; "
                           "0 = no blend", min=0.0, max=60.0, unit="s")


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
    gate_sigma: float = param(0.0, "a pose beyond jump_gate_m is still taken within this many "
                              "sigmas of the prediction (the along-corridor position is "
                              "uncertain after flying on vision); 0 = jump_gate_m only",
                              min=0.0, max=100.0)
    kalman: KalmanConfig = field(default_factory=KalmanConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)
    command: KnownInputConfig = field(default_factory=KnownInputConfig)
    vision: VisionFusionConfig = field(default_factory=VisionFusionConfig)
    heading: HeadingConfig = field(default_factory=HeadingConfig)
    reacquire: ReacquireConfig = field(default_factory=ReacquireConfig)
    body: BodyOffsetConfig = field(default_factory=BodyOffsetConfig)
