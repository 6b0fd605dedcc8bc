"""Frames for the visual odometry: each camera frame's image, rotation and (maybe) offsets,
released in stamp order.

The odometry needs every frame the vision found a rotation for, in order, whether or not
the corridor's offsets were found in it too (without them it ranges its features from its
own pose estimate). The image arrives first, the rotation next (vanishing_point_node), the
offsets last, and only for frames where corridor_pose_node succeeded. So a frame is
released once it has its image and its rotation and either its offsets, or a newer frame's
offsets arrived (this frame's never will: corridor_pose_node works in order), or the newest
rotation is `wait_s` newer (the pose node is failing or far behind). A frame that never
got a rotation (the vision skipped it, or found no Manhattan frame) is dropped when a newer
one is released. Stamps are integers (nanoseconds); values are opaque.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any


@dataclass
class Frame:
    stamp: int
    image: Any = None
    rotation: Any = None
    offset: Any = None


class FrameQueue:
    def __init__(self, wait_ns: int, max_pending: int = 30) -> None:
        if wait_ns < 0 or max_pending < 1:
            raise ValueError("wait_ns must be >= 0 and max_pending >= 1")
        self.wait_ns = wait_ns
        self.max_pending = max_pending
        self._frames: dict[int, Frame] = {}
        self._released: int | None = None
        self._newest_offset: int | None = None
        self._newest_rotation: int | None = None
        #: "released", "without offsets", "dropped" (no rotation), "late", "overflow"
        self.counts: Counter[str] = Counter()

    def reset(self) -> None:
        self._frames.clear()
        self._released = self._newest_offset = self._newest_rotation = None

    def add(self, key: str, stamp: int, value: Any) -> list[Frame]:
        """Store the image, rotation or offset of a frame; returns the frames now ready, in
        stamp order. A stamp at or before the last released one is late (dropped), unless
        it is more than a second older (time jumped back: start afresh)."""
        if key not in ("image", "rotation", "offset"):
            raise KeyError(f"unknown key {key!r}")
        if self._released is not None and stamp <= self._released:
            if stamp >= self._released - 1_000_000_000:
                self.counts["late"] += 1
                return []
            self.reset()
        frame = self._frames.setdefault(stamp, Frame(stamp))
        setattr(frame, key, value)
        if key == "offset":
            self._newest_offset = max(stamp, self._newest_offset or stamp)
        elif key == "rotation":
            self._newest_rotation = max(stamp, self._newest_rotation or stamp)
        while len(self._frames) > self.max_pending:
            del self._frames[min(self._frames)]
            self.counts["overflow"] += 1
        return self._ready()

    def _ready(self) -> list[Frame]:
        out: list[Frame] = []
        for stamp in sorted(self._frames):
            frame = self._frames[stamp]
            complete = frame.image is not None and frame.rotation is not None
            newer_rotation = self._newest_rotation is not None and self._newest_rotation > stamp
            if not complete:
                if newer_rotation and frame.rotation is None and any(
                        f.rotation is not None and f.image is not None and f.stamp > stamp
                        for f in self._frames.values()):
                    del self._frames[stamp]  # never to get a rotation
                    self.counts["dropped"] += 1
                    continue
                break  # wait for it: frames must go out in order
            given_up = (self._newest_offset is not None and self._newest_offset > stamp) or (
                self._newest_rotation is not None and
                self._newest_rotation - stamp >= self.wait_ns)
            if frame.offset is None and not given_up:
                break
            del self._frames[stamp]
            self._released = stamp
            self.counts["released"] += 1
            if frame.offset is None:
                self.counts["without offsets"] += 1
            out.append(frame)
        return out
