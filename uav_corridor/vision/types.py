"""The vision library's interface: parameters, segment labels, results and errors.

Frames: pixels are 0-based (u right, v down) and *undistorted* (the lens model of the
`CameraModel` has been applied to the segment end points); the camera optical frame is x right,
y down, z forward; the corridor frame is x along the corridor (ahead), y left, z up.
`R_c_from_k` (the `rotation` fields) takes corridor-frame vectors to the camera frame: its
columns are the corridor axes expressed in the camera frame (column 0 ahead, column 2 up).

No OpenCV or rclpy here, so the ROS layer can import this cheaply.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from uav_corridor.util.config import param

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


# --- parameters -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SegmentParams:
    """Line segment detection (EDLines by default, LSD as the alternative)."""

    detector: str = param("edlines", "line segment detector", choices=("edlines", "lsd"))
    min_length_px: float = param(14.0, "segments shorter than this are dropped",
                                 min=2.0, max=1000.0, unit="px")
    max_segments: int = param(250, "keep at most this many segments (the longest)",
                              min=8, max=10000)
    gradient_threshold: int = param(
        20, "EDLines gradient magnitude threshold (edge pixels below it are ignored)",
        min=1, max=255)
    anchor_threshold: int = param(0, "EDLines anchor threshold", min=0, max=255)
    sigma: float = param(1.0, "EDLines Gaussian smoothing sigma", min=0.1, max=5.0, unit="px")
    line_fit_error_px: float = param(1.0, "EDLines maximum line fit error",
                                     min=0.1, max=10.0, unit="px")
    nfa_validation: bool = param(True, "EDLines a-contrario (NFA) validation of the lines")


@dataclass(frozen=True)
class ClassifyParams:
    """Orientation histogram split into vertical / horizontal / diagonal (seed 2.1.3)."""

    histogram_bins: int = param(90, "bins of the length-weighted orientation histogram "
                                    "over 180 deg", min=18, max=720)
    max_roll_rad: float = param(0.44, "the vertical peak is searched within this angle of "
                                      "the image vertical", min=0.0, max=0.785, unit="rad")
    vertical_tolerance_rad: float = param(0.3, "segments within this angle of the vertical "
                                               "peak are vertical", min=0.01, max=0.785,
                                          unit="rad")
    horizontal_tolerance_rad: float = param(0.2, "segments within this angle of the "
                                                 "perpendicular of the vertical peak are "
                                                 "horizontal", min=0.01, max=0.785,
                                            unit="rad")


@dataclass(frozen=True)
class RansacParams:
    """RANSAC for the three orthogonal vanishing directions (seed eqs 2.1-2.3)."""

    iterations: int = param(200, "hypotheses drawn (evaluated at once, vectorised)",
                            min=1, max=100000)
    inlier_threshold_rad: float = param(
        0.02, "consensus threshold: a segment supports a direction when that direction is "
              "within this angle of the segment's interpretation plane", min=0.0005,
        max=0.3, unit="rad")
    seed: int = param(0, "random seed of the hypothesis sampler (fixed: repeatable results)",
                      min=0, max=2**31 - 1)
    score_segments: int = param(180, "hypotheses are ranked on at most this many of the "
                                     "longest segments (the refinement uses all)",
                                min=8, max=10000)
    local_optimisations: int = param(1, "best hypotheses refined before the final choice "
                                        "(LO-RANSAC)", min=1, max=50)
    refine_iterations: int = param(3, "Gauss-Newton iterations of the joint least-squares "
                                      "refinement on SO(3)", min=0, max=50)
    min_axis_inliers: int = param(3, "segments an axis needs to count as observed",
                                  min=2, max=1000)
    min_inlier_fraction: float = param(0.5, "length fraction of the segments that must "
                                            "support the frame (rejects noise)",
                                       min=0.0, max=1.0)
    max_corridor_angle_rad: float = param(
        0.75, "the corridor axis must be within this angle of the optical axis (else there "
              "is no finite vanishing point ahead)", min=0.1, max=1.5, unit="rad")


@dataclass(frozen=True)
class PrincipalLineParams:
    """Principal corridor-edge lines per quadrant (seed 2.1.5)."""

    candidates: int = param(6, "candidate lines kept per quadrant (the groups of segments "
                               "with the largest log-depth coverage)", min=1, max=8)
    cluster_tolerance_rad: float = param(
        0.006, "segments of a quadrant whose angles (through the VP) follow each other "
               "within this form one candidate line", min=1e-4, max=0.2, unit="rad")
    max_violations: int = param(
        2, "a candidate edge is ruled out by this many end points on the wrong side of it: "
           "vertical segments (walls) beyond it, lateral ones (floor, ceiling) short of it",
        min=1, max=1000)
    ambiguity_margin: float = param(
        3.0, "a segment that also fits another axis within this many consensus thresholds "
             "is ambiguous (on the image line joining two VPs) and not used", min=1.0,
        max=100.0)
    neighbour_rad: float = param(
        0.06, "candidates closer than this are neighbours (a trim edge beside a corner)",
        min=0.0, max=0.5, unit="rad")
    evidence_tolerance_rad: float = param(
        0.01, "an evidence end point within this angle of a candidate edge (plus "
              "evidence_margin_px) is on it, farther it is on one side", min=0.0, max=0.5,
        unit="rad")
    evidence_margin_px: float = param(
        3.0, "... plus this distance, over the point's distance from the VP (blur lengthens "
             "segments)", min=0.0, max=50.0, unit="px")
    evidence_min_radius: float = param(
        0.08, "end points closer than this to the VP are not used as evidence (the far end "
              "of the corridor; normalised image units)", min=0.0, max=1.0)
    min_segments: int = param(1, "segments a candidate line needs", min=1, max=1000)
    min_quadrants: int = param(3, "quadrants with a principal line needed for a pose "
                                  "(3 determine y_r and z_r, 4 also check them; one fewer "
                                  "with the known aspect)", min=3, max=4)
    min_radius: float = param(0.02, "end points closer than this to the finite VP are "
                                    "ignored (normalised image units, i.e. px / f)",
                              min=0.0, max=1.0)


@dataclass(frozen=True)
class CrossSectionParams:
    """The choice of one candidate edge per quadrant as a whole rectangle (issue 14).

    Every choice of candidates (or none) per quadrant is a hypothesis; the four edges of a
    W x H rectangle seen from one camera position over-determine y / W, z / H and the aspect
    H / W, so a hypothesis scores its edges' evidence plus the consistency of their
    de-rotated log slopes (docs/vision.md, "Cross-section")."""

    angle_sigma_rad: float = param(
        0.008, "angular noise of an edge line, for the consistency chi-square", min=1e-4,
        max=0.2, unit="rad")
    max_chi2: float = param(9.0, "a hypothesis with a larger consistency chi-square (per "
                                 "degree of freedom beyond the first: +3) is ruled out",
                            min=0.1, max=1000.0)
    consistency_gain: float = param(
        2.5, "log-likelihood ratio of one redundant constraint met exactly (a fourth edge, "
             "the known aspect) against chance", min=0.0, max=100.0)
    detection_rate: float = param(0.86, "probability that a quadrant's corner is among its "
                                        "candidate lines", min=0.01, max=0.99)
    edge_bias: float = param(-1.96, "log-likelihood ratio (corner against clutter) of a "
                                    "candidate line before its evidence", min=-100.0,
                             max=100.0)
    support_gain: float = param(0.37, "... per unit of log-depth coverage", min=0.0,
                                max=100.0)
    support_cap: float = param(2.5, "coverage counted at most per edge", min=0.1, max=100.0)
    relative_support_gain: float = param(
        2.36, "... times the coverage relative to the quadrant's best candidate", min=0.0,
        max=100.0)
    end_gain: float = param(0.37, "... per structure end on the line (door frames ending at "
                                  "the floor, tile joints at the walls)", min=0.0, max=100.0)
    end_cap: int = param(4, "structure ends counted at most per edge", min=0, max=1000)
    violation_cost: float = param(1.77, "... lost per evidence end point on the wrong side "
                                         "of the line", min=0.0, max=100.0)
    violation_cap: int = param(3, "violations counted at most per edge", min=0, max=1000)
    inner_neighbour_gain: float = param(
        1.02, "... for another candidate just inside the line (trims lie inside corners)",
        min=-100.0, max=100.0)
    outer_neighbour_gain: float = param(-1.36, "... for another candidate just outside it",
                                        min=-100.0, max=100.0)
    max_candidates: int = param(3, "candidates per quadrant tried in hypotheses (the best by "
                                   "their evidence)", min=1, max=8)
    prune_llr: float = param(-4.0, "candidates whose evidence is below this are not tried "
                                   "(clearly clutter)", min=-100.0, max=100.0)
    typical_aspect: float = param(1.2, "centre of the prior on a corridor's height / width "
                                       "(log-normal)", min=0.01, max=100.0)
    aspect_spread: float = param(0.5, "spread of that prior (in log aspect)", min=0.01,
                                 max=100.0)
    aspect_sigma: float = param(0.04, "log-aspect tolerance of the known corridor aspect "
                                      "(height / width from corridor_width_m, "
                                      "corridor_height_m)", min=0.001, max=2.0)
    min_aspect: float = param(0.33, "hypotheses implying a height / width below this are "
                                    "ruled out", min=0.01, max=100.0)
    max_aspect: float = param(3.0, "... or above this", min=0.01, max=100.0)
    distinct_offset: float = param(
        0.1, "hypotheses whose y_r or z_r differ by more than this are different "
             "cross-sections (the margin is taken to the best different one)", min=0.001,
        max=2.0)
    min_confidence: float = param(
        0.65, "below this confidence (the posterior of the chosen cross-section) the frame "
             "is ambiguous: ok false", min=0.0, max=1.0)


@dataclass(frozen=True)
class OffsetPrior:
    """A predicted offset (y_r, z_r) and its gate: hypotheses farther than `gate` in either
    offset are ruled out, nearer ones pay 0.5 (d / sigma)^2 (vision.tracking makes these)."""

    lateral: float
    vertical: float
    sigma: float
    gate: float


@dataclass(frozen=True)
class EstimatorParams:
    """Every tunable of `CorridorEstimator` (a ROS node declares them from this tree)."""

    segments: SegmentParams = field(default_factory=SegmentParams)
    classify: ClassifyParams = field(default_factory=ClassifyParams)
    ransac: RansacParams = field(default_factory=RansacParams)
    principal_lines: PrincipalLineParams = field(default_factory=PrincipalLineParams)
    cross_section: CrossSectionParams = field(default_factory=CrossSectionParams)
    min_segments: int = param(8, "fewer segments than this: no estimate", min=2, max=10000)
    corridor_width_m: float = param(0.0, "corridor width for metric y (0 = unknown)",
                                    min=0.0, max=100.0, unit="m")
    corridor_height_m: float = param(0.0, "corridor height for metric z (0 = unknown)",
                                     min=0.0, max=100.0, unit="m")


# --- results --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RotationResult:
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
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def failure(self) -> str:
        """The reason and its figures as one line ("" when ok)."""
        if self.reason is None:
            return ""
        return f"{self.reason.value} ({self.detail})" if self.detail else self.reason.value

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
class CorridorResult:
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

    @property
    def n_segments(self) -> int:
        return len(self.segments)

    @property
    def failure(self) -> str:
        """The reason and its figures as one line ("" when ok)."""
        if self.reason is None:
            return ""
        return f"{self.reason.value} ({self.detail})" if self.detail else self.reason.value
