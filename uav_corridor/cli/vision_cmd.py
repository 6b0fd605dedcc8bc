"""`uav-corridor estimate` and `uav-corridor validate`: the vision library from the shell.

    uav-corridor estimate IMAGE... (--camera camera.yaml | --fx F [--fy F --cx C --cy C])
                          [--json] [--overlay DIR] [--set ransac.iterations=300 ...]
    uav-corridor estimate --bag FILE.mcap [--topic /camera/image_raw] [--camera ...] --json
    uav-corridor validate [--out DIR] [--cases N] [--seed S]      synthetic sweeps
    uav-corridor validate --clutter 200,100 [--sizes 320x240,640x480] [--seeds 1,2]
                          [--cache DIR] [--out DIR]        cluttered corridors (issue 14)
    uav-corridor validate --yud ../shared/data/yud-train           York Urban rotation scores

`estimate` prints one line per image (one JSON object with --json) and goes on after an image
it cannot read or use; it exits 1 when any image could not be processed.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import sys
import time
import typing
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.tools.errors import UsageError
from uav_corridor.vision.params import EstimatorParams
from uav_corridor.vision.types import VisionError

# --- parameter overrides --------------------------------------------------------------------

def apply_overrides(params: Any, assignments: list[str]) -> Any:
    """`name=value` assignments (dotted names into the nested dataclasses) applied to a
    frozen params tree; values are YAML scalars. Raises UsageError for unknown names or values
    of the wrong type."""
    for assignment in assignments:
        name, sep, text = assignment.partition("=")
        if not sep:
            raise UsageError(f"--set expects NAME=VALUE, got {assignment!r}")
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise UsageError(f"--set {name}: cannot parse {text!r}") from None
        params = _replace_path(params, name.strip().split("."), value, name)
    return params


def _replace_path(obj: Any, path: list[str], value: Any, full: str) -> Any:
    fields = {f.name: f for f in dataclasses.fields(obj)}
    if path[0] not in fields:
        raise UsageError(f"unknown parameter {full!r} (known here: {', '.join(fields)})")
    current = getattr(obj, path[0])
    if len(path) > 1:
        if not dataclasses.is_dataclass(current):
            raise UsageError(f"unknown parameter {full!r}")
        return dataclasses.replace(obj, **{path[0]: _replace_path(current, path[1:], value,
                                                                  full)})
    if dataclasses.is_dataclass(current):
        raise UsageError(f"{full!r} is a parameter group, set one of its fields")
    kind = typing.get_type_hints(type(obj))[path[0]]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise UsageError(f"{full} must be a {kind.__name__}, got {value!r}")
    return dataclasses.replace(obj, **{path[0]: value})


def _params(args: argparse.Namespace) -> EstimatorParams:
    params = apply_overrides(EstimatorParams(), args.set or [])
    from uav_corridor.util.config import check_ranges

    try:
        check_ranges(params)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return params


# --- estimate -------------------------------------------------------------------------------

def add_estimate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("images", nargs="*", metavar="IMAGE", help="image files")
    parser.add_argument("--camera", type=Path, help="camera_info YAML (distortion honoured)")
    parser.add_argument("--fx", type=float, help="focal length [px] (instead of --camera)")
    parser.add_argument("--fy", type=float, help="vertical focal length [px] (default fx)")
    parser.add_argument("--cx", type=float, help="principal point u [px] (default centre)")
    parser.add_argument("--cy", type=float, help="principal point v [px] (default centre)")
    parser.add_argument("--json", action="store_true", help="one JSON object per line")
    parser.add_argument("--overlay", type=Path, metavar="DIR",
                        help="also write each image with the estimate drawn on it")
    parser.add_argument("--bag", type=Path, help="run over the image topic of an MCAP bag")
    parser.add_argument("--topic", default="/camera/image_raw",
                        help="image topic of --bag (default /camera/image_raw)")
    parser.add_argument("--camera-info-topic", default="/camera/camera_info",
                        help="CameraInfo topic of --bag, used without --camera/--fx")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="estimator parameter, e.g. ransac.iterations=300 (repeatable)")


class _Cameras:
    """The camera model for each image: from --camera (scaled to the image when only its
    resolution differs) or from --fx/--fy/--cx/--cy and the image size."""

    def __init__(self, args: argparse.Namespace) -> None:
        if args.camera is not None and args.fx is not None:
            raise UsageError("give either --camera or --fx/--fy/--cx/--cy, not both")
        self.base: CameraModel | None = None
        if args.camera is not None:
            try:
                self.base = CameraModel.load(args.camera)
            except CameraInfoError as exc:
                raise UsageError(str(exc)) from None
        self.args = args

    @property
    def given(self) -> bool:
        return self.base is not None or self.args.fx is not None

    def for_size(self, width: int, height: int) -> CameraModel:
        base, a = self.base, self.args
        if base is not None:
            if (base.width, base.height) == (width, height):
                return base
            if abs(base.width / base.height - width / height) > 0.01:
                raise ValueError(f"image is {width}x{height}, the camera file is "
                                 f"{base.width}x{base.height} (another aspect ratio)")
            return base.scaled(width, height)
        return CameraModel(a.fx, a.fy if a.fy is not None else a.fx,
                           a.cx if a.cx is not None else (width - 1) / 2,
                           a.cy if a.cy is not None else (height - 1) / 2, width, height)


def _record(name: str, result: Any = None, ms: float = math.nan,
            error: str | None = None) -> dict[str, Any]:
    if result is None:
        return {"image": name, "ok": False, "reason": "unreadable", "detail": error,
                "vp_px": None, "R_c_from_k": None, "y_r": None, "z_r": None, "n_segments": 0,
                "ms": None, "confidence": None}
    vp = result.vanishing_point
    rec = {"image": name, "ok": bool(result.ok),
           "reason": result.reason.value if result.reason else "", "detail": result.detail,
           "vp_px": None if vp is None else [round(vp[0], 3), round(vp[1], 3)],
           "R_c_from_k": None if result.rotation is None else
           np.round(result.rotation, 6).tolist(),
           "y_r": None if result.lateral is None else round(result.lateral, 5),
           "z_r": None if result.vertical is None else round(result.vertical, 5),
           "n_segments": int(result.n_segments), "ms": round(ms, 3),
           "confidence": None if result.confidence is None else round(result.confidence, 4)}
    if result.y_m is not None:
        rec["y_m"] = round(result.y_m, 4)
    if result.z_m is not None:
        rec["z_m"] = round(result.z_m, 4)
    return rec


def _print(rec: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(rec), flush=True)
    elif rec["ok"]:
        print(f"{rec['image']}: y_r {rec['y_r']:+.3f}  z_r {rec['z_r']:+.3f}  confidence "
              f"{rec['confidence']:.2f}  vp ({rec['vp_px'][0]:.1f}, {rec['vp_px'][1]:.1f}) px  "
              f"{rec['n_segments']} segments  {rec['ms']:.1f} ms", flush=True)
    else:
        detail = f" ({rec['detail']})" if rec["detail"] else ""
        print(f"{rec['image']}: not ok: {rec['reason']}{detail}", flush=True)


def _image_files(paths: list[str]) -> Iterator[tuple[str, np.ndarray | None, str]]:
    import cv2

    for name in paths:
        image = cv2.imread(name, cv2.IMREAD_COLOR)
        yield name, image, "" if image is not None else f"cannot read image {name}"


def _bag_images(args: argparse.Namespace, cameras: _Cameras
                ) -> Iterator[tuple[str, np.ndarray | None, str]]:
    try:
        from uav_corridor.bag.reader import read_messages
        from uav_corridor.ros.conversions.errors import MessageConversionError
        from uav_corridor.ros.conversions.image import camera_info_to_model, image_to_array
    except ImportError as exc:
        raise UsageError(f"--bag needs the bag reader and the ROS messages: {exc}") from None
    from uav_corridor.bag.errors import BagError

    from_bag = not cameras.given
    topics = [args.topic] + ([args.camera_info_topic] if from_bag else [])
    try:
        for msg in read_messages(args.bag, topics):
            if msg.topic == args.camera_info_topic:
                with contextlib.suppress(MessageConversionError):
                    cameras.base = camera_info_to_model(msg.message)
                continue
            name = f"{args.bag.name}@{msg.time_ns}"
            try:
                yield name, image_to_array(msg.message, as_bgr=True), ""
            except MessageConversionError as exc:
                yield name, None, str(exc)
    except (BagError, OSError) as exc:
        raise UsageError(f"cannot read bag {args.bag}: {exc}") from None


def run_estimate(args: argparse.Namespace) -> int:
    from uav_corridor.vision.estimator import CorridorEstimator
    from uav_corridor.vision.overlay import draw

    if bool(args.images) == bool(args.bag):
        raise UsageError("give image files or --bag FILE.mcap (one of the two)")
    cameras = _Cameras(args)
    if not cameras.given and not args.bag:
        raise UsageError("give --camera FILE or --fx F (and optionally --fy, --cx, --cy)")
    params = _params(args)
    if args.overlay is not None:
        args.overlay.mkdir(parents=True, exist_ok=True)
    source = _bag_images(args, cameras) if args.bag else _image_files(args.images)
    estimators: dict[CameraModel, CorridorEstimator] = {}
    failures = 0
    for index, (name, image, error) in enumerate(source):
        if image is None:
            failures += 1
            _print(_record(name, error=error), args.json)
            continue
        try:
            if not cameras.given and cameras.base is None:
                raise ValueError("no camera model yet (no CameraInfo before this image; "
                                 "give --camera or --fx)")
            camera = cameras.for_size(image.shape[1], image.shape[0])
            estimator = estimators.get(camera) or estimators.setdefault(
                camera, CorridorEstimator(camera, params))
            t0 = time.perf_counter()
            result = estimator.estimate(image)
            ms = 1e3 * (time.perf_counter() - t0)
        except (ValueError, VisionError) as exc:
            failures += 1
            _print(_record(name, error=str(exc)), args.json)
            continue
        _print(_record(name, result, ms), args.json)
        if args.overlay is not None:
            import cv2

            stem = Path(name).stem if not args.bag else f"frame_{index:06d}"
            cv2.imwrite(str(args.overlay / f"{stem}_overlay.png"), draw(image, result, camera))
    return 1 if failures else 0


# --- validate -------------------------------------------------------------------------------

def add_validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--yud", type=Path, metavar="DIR",
                        help="score the rotation on York Urban images (truth.json) instead")
    parser.add_argument("--out", type=Path, metavar="DIR",
                        help="write validation.md (or yud.md) and PNG plots here")
    parser.add_argument("--camera", type=Path,
                        help="camera_info YAML of the synthetic camera (default "
                             "config/camera.yaml, 320x240)")
    parser.add_argument("--cases", type=int, default=100,
                        help="random cases per envelope (default 100)")
    parser.add_argument("--per-point", type=int, default=3,
                        help="frames per point of each one-parameter sweep (default 3)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the random cases")
    parser.add_argument("--clutter", metavar="N[,N]",
                        help="instead: cluttered corridors, N frames per set at each size "
                             "(one count per size, e.g. 200,100)")
    parser.add_argument("--sizes", default="320x240,640x480",
                        help="image sizes of --clutter (default 320x240,640x480)")
    parser.add_argument("--seeds", default="1,2",
                        help="seeds of the --clutter sets (default 1,2: seed 1 is the set "
                             "the parameters were tuned on, others are held out)")
    parser.add_argument("--cache", type=Path, metavar="DIR",
                        help="keep --clutter renderings here (PNG) and reuse them")
    parser.add_argument("--pybullet", type=int, metavar="N",
                        help="instead: N corridors of the simulator rendered by PyBullet "
                             "(a second renderer), at each of --sizes")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="estimator parameter, e.g. ransac.iterations=300 (repeatable)")


def run_validate(args: argparse.Namespace) -> int:
    from uav_corridor.vision import report

    params = _params(args)
    if args.yud is not None:
        from uav_corridor.vision.yud import ValidationError, score_yud, summarise_yud

        try:
            scores = score_yud(args.yud, params)
        except ValidationError as exc:
            raise UsageError(str(exc)) from None
        summary = summarise_yud(scores)
        print(report.yud_text(summary))
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            (args.out / "yud.md").write_text(report.yud_markdown(scores, summary))
            print(f"wrote {args.out / 'yud.md'}")
        return 0
    if args.cases < 1 or args.per_point < 1:
        raise UsageError("--cases and --per-point must be >= 1")
    from uav_corridor.util.paths import config_file

    try:
        camera = CameraModel.load(args.camera or config_file("camera.yaml"))
    except CameraInfoError as exc:
        raise UsageError(str(exc)) from None
    if args.clutter is not None or args.pybullet is not None:
        return _validate_clutter(args, params, camera)
    results = report.run_all(camera, params, args.cases, args.per_point, args.seed,
                             progress=sys.stderr)
    print(report.envelope_table(results))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        path = report.write(results, args.out, camera)
        print(f"wrote {path} and plots in {args.out}")
    return 0


def _int_list(text: str, name: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{name} must be comma-separated integers, got {text!r}") from None
    return values


def _validate_clutter(args: argparse.Namespace, params: EstimatorParams,
                      camera: CameraModel) -> int:
    from uav_corridor.vision import report

    counts = _int_list(args.clutter or str(args.pybullet), "--clutter")
    seeds = _int_list(args.seeds, "--seeds")
    try:
        sizes = [tuple(int(v) for v in s.lower().split("x")) for s in args.sizes.split(",")]
    except ValueError:
        raise UsageError(f"--sizes must look like 320x240,640x480, got {args.sizes!r}") \
            from None
    if len(counts) == 1:
        counts *= len(sizes)
    if len(counts) != len(sizes) or min(counts) < 1 or any(len(s) != 2 for s in sizes):
        raise UsageError("--clutter needs one count >= 1 per size (or one for all)")
    from uav_corridor.vision.validation import TUNING_SEED

    labels = [(f"seed {s} ({'tuning' if s == TUNING_SEED else 'held out'})", s) for s in seeds]
    runs = []
    for size, count in zip(sizes, counts, strict=True):
        if args.pybullet is not None:
            runs.append(_pybullet_run(camera.scaled(*size), params, count, seeds[0]))
            continue
        runs += report.run_cluttered(camera, params, count, labels, [size], args.cache,
                                     progress=sys.stderr)
    print(report.clutter_table(runs))
    print()
    print(report.confidence_table(runs))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        what = f"--clutter {args.clutter}" if args.clutter else f"--pybullet {args.pybullet}"
        command = " ".join(["uav-corridor validate", what, "--sizes", args.sizes, "--seeds",
                            args.seeds, *(f"--set {a}" for a in args.set or [])])
        path = report.write_clutter(runs, args.out, command, None if args.pybullet is None
                                    else report.PYBULLET_DESCRIPTION)
        print(f"wrote {path} and plots in {args.out}")
    return 0


def _pybullet_run(camera: CameraModel, params: EstimatorParams, count: int, seed: int
                  ) -> Any:
    from uav_corridor.tools.bench.vision import pybullet_frames
    from uav_corridor.vision.estimator import CorridorEstimator
    from uav_corridor.vision.report import ClutterRun
    from uav_corridor.vision.validation import score_case

    print(f"validate: PyBullet corridors (seed {seed}), {camera.width}x{camera.height} "
          f"({count} frames)", file=sys.stderr, flush=True)
    estimator = CorridorEstimator(camera, params)
    return ClutterRun(f"PyBullet (seed {seed})", (camera.width, camera.height),
                      [score_case(estimator, case, frame, frame.image)
                       for case, frame in pybullet_frames(camera, count, seed)])


# --- the command-module interface (one module, two commands) ---------------------------------

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Both commands live here: the sub-parser's prog ("uav-corridor estimate") says which."""
    if parser.prog.split()[-1] == "validate":
        add_validate_arguments(parser)
    else:
        add_estimate_arguments(parser)


def run(args: argparse.Namespace) -> int:
    return run_validate(args) if args.command == "validate" else run_estimate(args)
