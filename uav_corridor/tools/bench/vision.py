"""`uav-corridor bench vision`: per-frame time of the corridor pipeline against OpenCV's line
detection alone, at 320x240 and 640x480, on one core.

Frames: synthetic corridors (moderate noise, varied poses), cluttered corridors (issue 14's
evaluation set: doors, trims, rails, lights, random size and degradations) and, when the
shared data is on this machine, the York Urban images resized to each size. Each frame is
timed twice in turn (detection alone: gray conversion + EDLines/LSD; then the whole
`estimate`), so both see the same machine load; the ratio of the medians is the pipeline's
cost over detection.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.paths import DataNotFoundError, require_shared_data
from uav_corridor.vision.estimator import CorridorEstimator
from uav_corridor.vision.params import EstimatorParams, SegmentParams
from uav_corridor.vision.segments import to_gray
from uav_corridor.vision.synthetic import NOISE_LEVELS, SyntheticFrame, render_corridor
from uav_corridor.vision.validation import Case

STAGES = ("detect", "classify", "vanishing_points", "principal_lines", "pose")
#: the camera of config/camera.yaml at 320x240: 77 deg horizontal field of view
HFOV_RAD = 2 * math.atan(160 / 200)


@dataclass(frozen=True)
class BenchRow:
    source: str
    size: tuple[int, int]
    frames: int
    total_median_ms: float
    total_p99_ms: float
    detect_alone_median_ms: float
    detect_alone_p99_ms: float
    stage_median_ms: dict[str, float]
    ok_rate: float
    segments_median: float

    @property
    def ratio(self) -> float:
        return self.total_median_ms / self.detect_alone_median_ms


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=300,
                        help="timed frames per size and source (default 300)")
    parser.add_argument("--sizes", default="320x240,640x480",
                        help="comma-separated WxH sizes (default 320x240,640x480)")
    parser.add_argument("--source", choices=("synthetic", "clutter", "yud", "both", "all"),
                        default="all",
                        help="frames: synthetic corridors, cluttered corridors, York Urban "
                             "images, both (synthetic and York Urban) or all (default)")
    parser.add_argument("--detector", choices=("edlines", "lsd"), default="edlines")
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="time the totals and the detection by the wall clock or by this "
                             "process's CPU time (steadier on a loaded machine; the stage "
                             "columns are always wall clock)")
    parser.add_argument("--threads", type=int, default=1,
                        help="OpenCV threads (default 1: one core)")


def synthetic_frames(size: tuple[int, int], count: int = 12) -> tuple[CameraModel, list]:
    camera = CameraModel.from_fov(size[0], size[1], HFOV_RAD)
    rng = np.random.default_rng(7)
    frames = []
    for i in range(count):
        y, z, roll, pitch, yaw = rng.uniform(-1, 1, 5) * (0.6, 0.6, 0.17, 0.17, 0.26)
        frames.append(render_corridor(camera, y_m=float(y), z_m=float(z) * 1.25,
                                      roll_rad=float(roll), pitch_rad=float(pitch),
                                      yaw_rad=float(yaw), noise="moderate", seed=i).image)
    return camera, frames


def clutter_frames(size: tuple[int, int], count: int = 24) -> tuple[CameraModel, list]:
    """Cluttered corridors of the validation set (seed 1) at this size."""
    from uav_corridor.vision.validation import cluttered_cases, render_case

    camera = CameraModel.from_fov(size[0], size[1], HFOV_RAD)
    return camera, [render_case(camera, case).image for case in cluttered_cases(count, 1)]


def pybullet_frames(camera: CameraModel, count: int, seed: int = 0
                    ) -> list[tuple[Case, SyntheticFrame]]:
    """Corridors of the team's simulator, rendered by PyBullet (sim.world, sim.camera: another
    renderer and another scene than vision.synthetic) with their truth: random sizes in the
    issue-14 ranges, door spacing / size, baseboards, tiles and lights varied, offsets to
    +-0.7, yaw +-15 deg, pitch and roll +-10 deg, moderate noise. One PyBullet client per
    corridor (a few per call)."""
    from uav_corridor.common.corridor import CorridorGeometry
    from uav_corridor.sim.camera import Renderer, view_matrix
    from uav_corridor.sim.world import DecorConfig, RoomConfig, build_world_spec
    from uav_corridor.vision.synthetic import CorridorScene, degrade, rotation_from_attitude

    rng = np.random.default_rng(seed + 7 * 2**20)
    out: list[tuple[Case, SyntheticFrame]] = []
    per_world = 8
    for start in range(0, count, per_world):
        half_w, half_h = rng.uniform(0.9, 1.6), rng.uniform(1.1, 1.5)
        corridor = CorridorGeometry(origin_m=(4.0, 0.0, half_h), length_m=20.0,
                                    width_m=2 * half_w, height_m=2 * half_h)
        decor = DecorConfig(tile_size_m=float(rng.choice([0.0, 0.3, 0.5, 0.6])),
                            door_spacing_m=float(rng.uniform(2.0, 6.0)),
                            door_width_m=float(rng.uniform(0.8, 1.2)),
                            door_height_m=float(rng.uniform(1.9, 2.2)),
                            light_spacing_m=float(rng.choice([0.0, 2.0, 3.0])),
                            baseboard_height_m=float(rng.choice([0.0, 0.08, 0.12])))
        room = RoomConfig(max_m=(4.0, 4.0, max(4.0, 2 * half_h + 0.5)))
        renderer = Renderer(build_world_spec(corridor, room, decor), camera)
        scene = CorridorScene(width_m=2 * half_w, height_m=2 * half_h, length_m=20.0)
        try:
            for i in range(start, min(count, start + per_world)):
                y, z = rng.uniform(-0.7, 0.7, 2)
                roll, pitch = rng.uniform(-1.0, 1.0, 2) * math.radians(10)
                yaw = rng.uniform(-1.0, 1.0) * math.radians(15)
                x_m = float(rng.uniform(0.5, 4.0))
                rotation = rotation_from_attitude(roll, pitch, yaw)
                position = np.array([x_m, y * half_w, z * half_h])
                world_from_optical = corridor.world_from_corridor() @ rotation.T
                image = renderer.render_view(view_matrix(world_from_optical,
                                                         corridor.to_world(position)))
                image = degrade(image, NOISE_LEVELS["moderate"], seed=i)
                ahead = rotation[:, 0]
                vp = (float(camera.fx * ahead[0] / ahead[2] + camera.cx),
                      float(camera.fy * ahead[1] / ahead[2] + camera.cy))
                case = Case(float(y), float(z), float(roll), float(pitch), float(yaw),
                            "moderate", i)
                out.append((case, SyntheticFrame(image, camera, rotation, vp, float(y),
                                                 float(z), position[1], position[2],
                                                 scene)))
        finally:
            renderer.close()
    return out


def yud_frames(size: tuple[int, int]) -> tuple[CameraModel, list] | None:
    try:
        directory = require_shared_data("yud-train")
    except DataNotFoundError:
        return None
    from uav_corridor.vision.yud import load_yud

    entries = load_yud(directory)
    fx, fy, cx, cy = entries[0]["K"]
    images = [cv2.imread(str(directory / e["image"]), cv2.IMREAD_COLOR) for e in entries]
    images = [im for im in images if im is not None]
    if not images:
        return None
    h, w = images[0].shape[:2]
    camera = CameraModel(fx, fy, cx, cy, w, h).scaled(*size)
    return camera, [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in images]


def measure(source: str, camera: CameraModel, images: list, frames: int,
            params: EstimatorParams, clock: str = "wall") -> BenchRow:
    estimator = CorridorEstimator(camera, params)
    # "cpu": this process's CPU time, which a machine shared with other jobs inflates much
    # less than the wall clock (waiting for a core is not counted)
    now = time.process_time if clock == "cpu" else time.perf_counter
    for image in images:                                  # warm up
        estimator.estimate(image)
    alone, total, oks, segs = [], [], [], []
    stages: dict[str, list[float]] = {s: [] for s in STAGES}
    for i in range(frames):
        image = images[i % len(images)]
        t0 = now()
        estimator.detector.detect_raw(to_gray(image))
        alone.append(1e3 * (now() - t0))
        t0 = now()
        result = estimator.estimate(image)
        total.append(1e3 * (now() - t0))
        oks.append(result.ok)
        segs.append(result.n_segments)
        for stage in STAGES:
            if stage in result.timings_ms:
                stages[stage].append(result.timings_ms[stage])
    return BenchRow(source, (camera.width, camera.height), frames,
                    float(np.median(total)), float(np.percentile(total, 99)),
                    float(np.median(alone)), float(np.percentile(alone, 99)),
                    {s: float(np.median(v)) for s, v in stages.items() if v},
                    float(np.mean(oks)), float(np.median(segs)))


def format_rows(rows: list[BenchRow]) -> str:
    head = ("| source | size | frames | total median ms | total p99 ms | detection alone "
            "median ms | p99 ms | ratio | " + " | ".join(STAGES) + " | ok | segments |")
    lines = [head, "|" + " --- |" * (10 + len(STAGES))]
    for r in rows:
        stage = " | ".join(f"{r.stage_median_ms.get(s, math.nan):.3f}" for s in STAGES)
        lines.append(f"| {r.source} | {r.size[0]}x{r.size[1]} | {r.frames} | "
                     f"{r.total_median_ms:.3f} | {r.total_p99_ms:.3f} | "
                     f"{r.detect_alone_median_ms:.3f} | {r.detect_alone_p99_ms:.3f} | "
                     f"{r.ratio:.2f} | {stage} | {100 * r.ok_rate:.0f}% | "
                     f"{r.segments_median:.0f} |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.errors import UsageError

    try:
        sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes.split(",")]
    except ValueError:
        raise UsageError(f"--sizes must look like 320x240,640x480, got {args.sizes!r}") from None
    if args.frames < 1 or any(len(s) != 2 or min(s) < 32 for s in sizes):
        raise UsageError("--frames must be >= 1 and every size at least 32x32")
    cv2.setNumThreads(args.threads)
    params = EstimatorParams(segments=SegmentParams(detector=args.detector))
    rows = []
    for size in sizes:
        if args.source in ("synthetic", "both", "all"):
            camera, images = synthetic_frames(size)
            rows.append(measure("synthetic", camera, images, args.frames, params, args.clock))
        if args.source in ("clutter", "all"):
            camera, images = clutter_frames(size)
            rows.append(measure("clutter", camera, images, args.frames, params, args.clock))
        if args.source in ("yud", "both", "all"):
            loaded = yud_frames(size)
            if loaded is None:
                print(f"York Urban images not found: skipped at {size[0]}x{size[1]}")
            else:
                rows.append(measure("yud", *loaded, args.frames, params, args.clock))
    print(f"uav-corridor bench vision ({args.detector}, {args.threads} OpenCV thread(s), "
          f"{args.clock} clock; "
          "ratio = total / detection alone, medians)")
    print(format_rows(rows))
    return 0
