"""A temporal gate on the corridor offsets: the previous estimate and its velocity gate the
next frame's cross-section hypotheses (issue 14).

    tracker = OffsetTracker(TrackingParams())
    prior = tracker.prior(stamp_s)                   # None while no track
    result = estimator.estimate_pose(segments, vp, rotation, prior=prior)
    state = tracker.update(result, stamp_s)

A track starts from an estimate with confidence >= `start_confidence`. While tracking, the
prediction (last offsets + velocity x dt) gates the hypotheses (`OffsetPrior`: ruled out
beyond `gate` + `gate_growth_per_s` x dt, a Gaussian pull of width `sigma` inside), so a door
top or a light strip that would make a clearly different cross-section for a frame or two
is not taken. The velocity is an alpha-beta filter on the accepted offsets. The track is
*lost* (a clean reset: no prior, no velocity) after `max_misses` consecutive frames without
an estimate in the gate, after `max_gap_s` without one, or when `max_contradictions` of the
last `contradiction_window` frames contradict it (the track, not the frames, was wrong): the
frame's best ungated hypothesis lies outside the gate and either beats the gated choice by
`reset_margin`, or there was no gated choice and the frame alone is at least
`start_confidence` sure of it. `update` says `RESET`; the caller may then estimate the frame
again without the prior and give that to `update` to start the next track at once.

Frames: offsets y_r, z_r normalised (vision.types.CorridorResult); stamps in seconds.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass

from uav_corridor.util.config import param
from uav_corridor.vision.types import CorridorResult, FailureReason, OffsetPrior


@dataclass(frozen=True)
class TrackingParams:
    """The temporal gate of corridor_pose_node (and of any caller that wants one)."""

    enabled: bool = param(True, "gate each frame's cross-section hypotheses around the "
                                "tracked offsets (vision.tracking)")
    gate: float = param(0.15, "hypotheses farther than this from the predicted y_r or z_r "
                              "are ruled out", min=0.01, max=2.0)
    gate_growth_per_s: float = param(0.5, "the gate widens by this per second since the last "
                                          "accepted estimate", min=0.0, max=100.0,
                                     unit="1/s")
    sigma: float = param(0.05, "width of the pull towards the prediction inside the gate",
                         min=0.001, max=10.0)
    start_confidence: float = param(0.9, "a track starts only from an estimate at least "
                                         "this confident", min=0.0, max=1.0)
    velocity_gain: float = param(0.3, "alpha-beta filter gain of the offset velocity",
                                 min=0.0, max=1.0)
    max_speed_per_s: float = param(2.0, "the velocity is clipped to this (offset units per "
                                        "second)", min=0.0, max=100.0, unit="1/s")
    max_misses: int = param(8, "consecutive frames without an estimate in the gate after "
                               "which the track is lost", min=1, max=100000)
    max_gap_s: float = param(1.0, "time without an accepted estimate after which the track "
                                  "is lost", min=0.0, max=3600.0, unit="s")
    reset_margin: float = param(4.0, "an ungated hypothesis outside the gate that beats the "
                                     "gated choice by this score contradicts the track",
                                min=0.0, max=1000.0)
    max_contradictions: int = param(3, "contradicting frames (of the last "
                                       "contradiction_window) after which the track is lost",
                                    min=1, max=100000)
    contradiction_window: int = param(6, "frames over which contradictions are counted",
                                      min=1, max=100000)


class TrackStatus(enum.Enum):
    LOST = "lost"            # no track: frames are estimated without a prior
    STARTED = "started"      # this frame started a track
    TRACKING = "tracking"    # this frame's estimate was accepted in the gate
    COASTING = "coasting"    # no estimate in the gate this frame; the track goes on
    RESET = "reset"          # the track was lost on this frame


@dataclass(frozen=True)
class TrackState:
    status: TrackStatus
    lateral: float | None           # the track's offsets after this frame (None: lost)
    vertical: float | None
    lateral_rate_per_s: float
    vertical_rate_per_s: float
    misses: int
    contradictions: int             # of the last contradiction_window frames


class OffsetTracker:
    """The temporal gate; one per image stream (not thread-safe)."""

    def __init__(self, params: TrackingParams | None = None) -> None:
        self.params = TrackingParams() if params is None else params
        self.resets = 0
        self._clear()

    def _clear(self) -> None:
        self._y: float | None = None
        self._z: float | None = None
        self._vy = self._vz = 0.0
        self._stamp_s = -math.inf
        self._misses = 0
        self._recent: deque[bool] = deque(maxlen=self.params.contradiction_window)

    @property
    def tracking(self) -> bool:
        return self._y is not None

    @property
    def last_stamp_s(self) -> float:
        """Stamp of the last accepted estimate (-inf without a track)."""
        return self._stamp_s

    def reset(self) -> None:
        """Forget the track (e.g. the camera or the corridor changed)."""
        self._clear()

    def prior(self, stamp_s: float) -> OffsetPrior | None:
        """The gate for a frame at `stamp_s` (None without a track or when disabled)."""
        p = self.params
        if not p.enabled or self._y is None or self._z is None:
            return None
        dt = max(0.0, stamp_s - self._stamp_s)
        return OffsetPrior(self._y + self._vy * dt, self._z + self._vz * dt, p.sigma,
                           p.gate + p.gate_growth_per_s * dt)

    def update(self, result: CorridorResult, stamp_s: float,
               prior: OffsetPrior | None = None) -> TrackState:
        """Take the frame's result (estimated with `prior`, the gate `prior(stamp_s)` gave);
        returns the track after it."""
        p = self.params
        if not p.enabled:
            return self._state(TrackStatus.LOST)
        if self._y is None:
            if result.ok and (result.confidence or 0.0) >= p.start_confidence:
                self._accept(result, stamp_s, fresh=True)
                return self._state(TrackStatus.STARTED)
            return self._state(TrackStatus.LOST)
        self._recent.append(prior is not None and self._contradicted(result, prior))
        if sum(self._recent) >= p.max_contradictions:
            return self._lose()
        if result.ok:
            self._accept(result, stamp_s, fresh=False)
            return self._state(TrackStatus.TRACKING)
        self._misses += 1
        if self._misses >= p.max_misses or stamp_s - self._stamp_s > p.max_gap_s:
            return self._lose()
        return self._state(TrackStatus.COASTING)

    def _contradicted(self, result: CorridorResult, prior: OffsetPrior) -> bool:
        """The best ungated hypothesis is outside the gate and clearly better than the gated
        choice, or sure of itself when nothing was in the gate."""
        if not result.hypotheses:
            return False
        y, z, score = result.hypotheses[0]
        outside = abs(y - prior.lateral) > prior.gate or abs(z - prior.vertical) > prior.gate
        if not outside:
            return False
        if result.ok:
            return result.score is not None and score - result.score > self.params.reset_margin
        return result.reason is FailureReason.OUTSIDE_GATE and \
            (result.confidence or 0.0) >= self.params.start_confidence

    def _accept(self, result: CorridorResult, stamp_s: float, fresh: bool) -> None:
        p = self.params
        y, z = float(result.lateral), float(result.vertical)  # type: ignore[arg-type]
        if not fresh and self._y is not None and self._z is not None:
            dt = stamp_s - self._stamp_s
            if dt > 1e-6:
                gain, cap = p.velocity_gain, p.max_speed_per_s
                self._vy += gain * ((y - self._y) / dt - self._vy)
                self._vz += gain * ((z - self._z) / dt - self._vz)
                self._vy, self._vz = (max(-cap, min(cap, v)) for v in (self._vy, self._vz))
        else:
            self._vy = self._vz = 0.0
        self._y, self._z, self._stamp_s = y, z, stamp_s
        self._misses = 0

    def _lose(self) -> TrackState:
        self.resets += 1
        self._clear()
        return self._state(TrackStatus.RESET)

    def _state(self, status: TrackStatus) -> TrackState:
        return TrackState(status, self._y, self._z, self._vy, self._vz, self._misses,
                          sum(self._recent))
