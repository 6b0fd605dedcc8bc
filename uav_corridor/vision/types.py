"""The vision library's interface: segment labels, results and errors (its parameters are in
vision.params).

Frames: pixels are 0-based (u right, v down) and *undistorted* (the lens model of the
`CameraModel` has been applied to the segment end points); the camera optical frame is x right,
y down, z forward; the corridor frame is x along the corridor (ahead), y left, z up.
`R_c_from_k` (the `rotation` fields) takes corridor-frame vectors to the camera frame: its
columns are the corridor axes expressed in the camera frame (column 0 ahead, column 2 up).

No OpenCV or rclpy here, so the ROS layer can import this cheaply.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

# --- errors ---------------------------------------------------------------------------------


class VisionError(Exception):
    """Base of the vision library's errors."""


class InvalidImageError(VisionError, ValueError):
    """The caller passed something that is not an 8-bit gray or BGR image (a programming
    error: wrong type, dtype, shape or size for the camera)."""


class InvalidSegmentsError(VisionError, ValueError):
    """Segment, label, vanishing-point or rotation arrays of the wrong shape or with
    non-finite values (a programming error in the caller)."""


# --- failure reasons ------------------------------------------------------------------------


class FailureReason(enum.Enum):
    """Why a frame gave no estimate (`ok` False). The value is the short text that
    /diagnostics counts; the result's `detail` carries the figures of the case."""

    IMAGE_TOO_SMALL = "image too small"
    TOO_FEW_SEGMENTS = "too few segments"
    NUMERICAL_FAILURE = "numerical failure"
    NO_HYPOTHESIS = "no vanishing point hypothesis"
    NO_MANHATTAN_FRAME = "no Manhattan frame"
    DEGENERATE_GEOMETRY = "degenerate geometry"
    NO_FINITE_VP = "no finite VP"
    NO_ROTATION = "no rotation"
    NO_PRINCIPAL_LINE = "no principal line"
    #: the candidate edges form no rectangle consistent with one camera position (their
    #: log-slope residual, or the known aspect, rules out every choice)
    INCONSISTENT_CROSS_SECTION = "inconsistent cross-section"
    #: two clearly different cross-sections are about equally supported (confidence below
    #: `cross_section.min_confidence`)
    AMBIGUOUS_CROSS_SECTION = "ambiguous cross-section"
    #: no cross-section within the temporal gate of the tracked offsets (vision.tracking)
    OUTSIDE_GATE = "outside the temporal gate"
    FROZEN = "frozen"  # the camera's content stopped changing (vision.frozen)


# --- labels ---------------------------------------------------------------------------------


class SegmentClass(enum.IntEnum):
    """Orientation class of a segment from the orientation histogram (seed 2.1.3)."""

    VERTICAL = 0    # near the dominant vertical image direction (L_v)
    HORIZONTAL = 1  # near the perpendicular image direction (L_h)
    DIAGONAL = 2    # everything else: candidates for the finite vanishing point (L_d)


class Axis(enum.IntEnum):
    """Corridor axis a segment supports (its 3-D direction), or NONE for an outlier."""

    NONE = -1
    AHEAD = 0  # corridor x: lines converging at the finite vanishing point
    LEFT = 1   # corridor y: lines across the corridor
    UP = 2     # corridor z: vertical lines


class Quadrant(enum.IntEnum):
    """The four corridor edges around the finite VP (seed 2.1.5, L_Q1..L_Q4)."""

    RIGHT_CEILING = 0
    RIGHT_FLOOR = 1
    LEFT_CEILING = 2
    LEFT_FLOOR = 3


# --- inputs ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class OffsetPrior:
    """A predicted offset (y_r, z_r) and its gate: hypotheses farther than `gate` in either
    offset are ruled out, nearer ones pay 0.5 (d / sigma)^2 (vision.tracking makes these)."""

    lateral: float
    vertical: float
    sigma: float
    gate: float


# --- results --------------------------------------------------------------------------------


class _FrameOutcome:
    """What both stages' results say of a frame's outcome (the dataclasses below have the
    fields `reason`, `detail` and `segments`)."""

    reason: FailureReason | None
    detail: str
    segments: np.ndarray

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def failure(self) -> str:
        """The reason and its figures as one line ("" when ok)."""
        if self.reason is None:
            return ""
        return f"{self.reason.value} ({self.detail})" if self.detail else self.reason.value


@dataclass(frozen=True, eq=False)
class RotationResult(_FrameOutcome):
    """Stage 1: segments, their classes, the Manhattan frame and the finite VP.

    `rotation` is set whenever a Manhattan frame was found, also when `ok` is False because
    the corridor axis is too far from the optical axis (no finite VP ahead).
    """

    ok: bool
    reason: FailureReason | None         # None when ok
    detail: str                          # the reason with its figures ("" when ok)
    segments: np.ndarray                 # (N, 4) undistorted px
    labels: np.ndarray                   # (N,) int8 SegmentClass
    support: np.ndarray                  # (N,) int8 Axis the segment supports (-1: none)
    rotation: np.ndarray | None          # 3x3 R_c_from_k
    vanishing_point: tuple[float, float] | None  # finite VP of the corridor axis, px
    inliers: tuple[int, int, int]        # segments supporting (ahead, left, up)
    residuals_rad: tuple[float, float, float]  # RMS angle of the supporting segments
    timings_ms: dict[str, float]

    @property
    def segment_set(self) -> SegmentSet:
        """What stage 2 needs of this frame's segments (the /vision/segments message)."""
        return SegmentSet(self.segments, self.labels, self.support)


@dataclass(frozen=True, eq=False)
class SegmentSet:
    """Stage 1's segments of one frame as stage 2 takes them: end points, classes and the
    corridor axis each supports (the layout of /vision/segments, docs/ARCHITECTURE.md)."""

    lines_px: np.ndarray   # (N, 4) float64 undistorted px: u0, v0, u1, v1
    labels: np.ndarray     # (N,) int8 SegmentClass
    support: np.ndarray    # (N,) int8 Axis the segment supports (-1: none)

    def __post_init__(self) -> None:
        n = len(self.lines_px)
        if np.shape(self.lines_px) != (n, 4) or np.shape(self.labels) != (n,) or \
                np.shape(self.support) != (n,):
            raise InvalidSegmentsError(
                f"segments {np.shape(self.lines_px)}, labels {np.shape(self.labels)} and "
                f"support {np.shape(self.support)} must be (N, 4), (N,) and (N,)")

    def __len__(self) -> int:
        return len(self.lines_px)


@dataclass(frozen=True)
class PrincipalLine:
    """One corridor edge through the finite VP.

    `angle_rad` is the edge's angle in the de-rotated (corridor-aligned) image, measured from
    its horizontal axis, in (0, pi/2); `points_px` are two undistorted pixels on the line
    (the VP and where the line leaves the image, or a point 1 normalised unit away).
    """

    quadrant: Quadrant
    angle_rad: float
    n_segments: int
    weight: float                       # summed weights of the final fit
    points_px: tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, eq=False)
class CorridorResult(_FrameOutcome):
    """Stage 2 (and the whole pipeline): principal lines and the corridor offsets.

    `lateral` = y_r = y / (width / 2) and `vertical` = z_r = z / (height / 2): 0 on the centre
    line, +1 at the left wall / ceiling. `y_m`, `z_m` are metric when the corridor size is
    given in the parameters, else None.
    """

    ok: bool
    reason: FailureReason | None
    detail: str
    rotation: np.ndarray | None
    vanishing_point: tuple[float, float] | None
    lateral: float | None
    vertical: float | None
    y_m: float | None
    z_m: float | None
    principal_lines: tuple[PrincipalLine | None, ...]  # indexed by Quadrant
    pose_residual: float | None  # log-slope inconsistency of the 4 lines (0: exact)
    segments: np.ndarray
    labels: np.ndarray
    support: np.ndarray
    inliers: tuple[int, int, int]
    residuals_rad: tuple[float, float, float]
    timings_ms: dict[str, float]
    #: posterior probability of the chosen cross-section against every different one and
    #: against "too few corners among the lines" (docs/vision.md); also set on a frame that
    #: was ambiguous (below cross_section.min_confidence); None without any hypothesis
    confidence: float | None = None
    #: the log odds of that (logit of `confidence`)
    margin: float | None = None
    #: height / width the chosen edges imply (None with fewer than three edges)
    aspect: float | None = None
    #: the best few distinct cross-sections, best first: (y_r, z_r, score), without the
    #: temporal gate (the choice may be another one when a prior gated the frame)
    hypotheses: tuple[tuple[float, float, float], ...] = ()
    #: score (log posterior odds against clutter) of the chosen cross-section
    score: float | None = None
