"""Core types of the estimation chain (world frame: REP-103 ENU, z up; body: FLU)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from uav_corridor.common.measurements import StateEstimate


class EstimationError(ValueError):
    """Base of the estimation core's errors."""


class InvalidMeasurementError(EstimationError):
    """A measurement with NaN/inf values or values outside what is physically possible."""


class EstimatorConfigError(EstimationError):
    """A configuration the estimator cannot run with (bad poles, unsupported combination)."""


class Event(enum.Enum):
    """What one measurement did to the estimator (the node counts these in /diagnostics)."""

    INITIALISED = "initialised"  # first measurement: state set from it
    UPDATED = "updated"  # predicted to its stamp and corrected by it
    DUPLICATE = "duplicate"  # same stamp as the last one: dropped
    OUT_OF_ORDER = "out_of_order"  # slightly older than the last one: dropped
    RESET_TIME_BACKWARDS = "reset_time_backwards"  # much older (bag loop, sim reset): restart
    REINITIALISED_GAP = "reinitialised_gap"  # after a gap longer than max_gap_s: restart
    REJECTED_JUMP = "rejected_jump"  # innovation beyond the gate: dropped
    REINITIALISED_JUMP = "reinitialised_jump"  # too many jumps in a row: restart at it
    VISION_FUSED = "vision_fused"  # corridor offsets incorporated
    VISION_REJECTED = "vision_rejected"  # offsets beyond the gate
    VISION_STALE = "vision_stale"  # offsets older than max_age_s, or before any pose
    VISION_POSITION_REJECTED = "vision_position_rejected"  # y, z beyond the gate
    VISION_ODOMETRY_REJECTED = "vision_odometry_rejected"  # distance travelled beyond it
    VISION_YAW_REJECTED = "vision_yaw_rejected"  # yaw beyond the gate
    VISION_ODOMETRY_RESTARTED = "vision_odometry_restarted"  # its offset set anew
    VISION_WIDENED = "vision_widened"  # rejected too often: variance widened, then fused
    REACQUIRED = "reacquired"  # mocap back after the vision alone: blended in


@dataclass(frozen=True)
class Step:
    """The outcome of one measurement: the event and, when the estimate advanced to the
    measurement's stamp, the new estimate (to publish, stamped with that measurement)."""

    event: Event
    estimate: StateEstimate | None = None
    also: tuple[Event, ...] = ()  # further events of the same measurement (counted too)
