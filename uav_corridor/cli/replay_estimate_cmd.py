"""`uav-corridor replay-estimate FLIGHT_DIR`: replay a flight's bag through the vision nodes
and the observer (no sim) and compare the replayed estimate with the flight's.

    uav-corridor replay-estimate out/20261217-032436 --out /tmp/replay

FLIGHT_DIR is one flight of `./run demo` (its bag `flight/`, its `logs/*.params.yaml` and,
for the vision-only segment's window, its report.json). Prints the RMS of the position
difference (3-D and per axis), its max and the samples, over the vision-only segment and
over the whole flight, with the verdict against TARGET_M (`tools.flights.replay`).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from uav_corridor.tools.errors import UsageError

#: issue 15: the replayed estimate equals the flight's within this RMS
TARGET_M = 0.01


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("flight_dir", type=Path,
                        help="a flight's directory (<out>/<stamp>/ of `./run demo`)")
    parser.add_argument("--out", type=Path, default=None,
                        help="where the replay's bag and logs go (default: a new temporary "
                             "directory)")
    parser.add_argument("--rate", type=float, default=0.25,
                        help="playback speed factor (default 0.25: the vision must process "
                             "every frame, lower it on a loaded machine)")


def _line(name: str, c: object) -> str:
    from uav_corridor.tools.flights.replay import Comparison

    assert isinstance(c, Comparison)
    if not c.samples:
        return f"{name}: no common samples"
    x, y, z = (v * 100 for v in c.rms_axes_m)
    verdict = "pass" if c.rms_m <= TARGET_M else "FAIL"
    return (f"{name} ({c.first_s:.2f} to {c.last_s:.2f} s): RMS {c.rms_m * 100:.2f} cm "
            f"(x {x:.2f}, y {y:.2f}, z {z:.2f} cm), max {c.max_m * 100:.2f} cm, "
            f"{c.samples} samples: {verdict} (target {TARGET_M * 100:g} cm)")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.flights.replay import (
        ReplayError,
        compare,
        flight_bag,
        replay_estimate,
        vision_window,
    )

    if not args.rate > 0:
        raise UsageError(f"--rate {args.rate:g} must be positive")
    out = args.out if args.out is not None else Path(tempfile.mkdtemp(prefix="replay-"))
    try:
        bag = flight_bag(args.flight_dir)
        run = replay_estimate(args.flight_dir, out, args.rate)
    except ReplayError as exc:
        raise UsageError(str(exc)) from None
    played = run.inputs
    print(f"replayed {bag} in {run.wall_s:.0f} s at rate {args.rate:g} into {run.bag}; the "
          f"vision processed {run.frames_processed} of the {played.frames} frames played; the "
          f"bag lacks {played.missing} frames the flight's vision processed, and "
          f"{played.shared_stamps} stamps carry several images")
    whole = compare(bag, run.bag)
    window = vision_window(args.flight_dir)
    results = [whole]
    if window is None:
        print("vision-only segment: not in the flight's report.json")
    else:
        t0, t1 = window
        segment = compare(bag, run.bag, t0, t1)
        print(_line("vision-only segment", segment))
        results.append(segment)
    print(_line("whole flight", whole))
    return 0 if all(c.samples and c.rms_m <= TARGET_M for c in results) else 1
