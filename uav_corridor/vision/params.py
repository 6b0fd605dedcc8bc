"""The vision library's parameters: every tunable of `CorridorEstimator`, stage by stage.

`EstimatorParams` is the tree a ROS node declares (ros.parameters.declare_config); each stage
takes its own branch. Units are in the field names and descriptors; angles are radians,
"normalised image units" are pixels over the focal length.

No OpenCV or rclpy here, so the ROS layer can import this cheaply.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uav_corridor.util.config import param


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
