"""Frame sources: a V4L2 device, a network stream, a video file or an image directory / glob.

`parse_source(text)` turns the camera_node `source` parameter into a `SourceSpec`;
`open_source(spec)` makes the matching `FrameSource`. OpenCV's VideoCapture does the device,
stream (FFmpeg: http MJPEG, rtsp, udp, ...) and video-file decoding; image files are read with
cv2.imread. Sources raise the typed errors below, which `FrameGrabber` turns into back-off,
skip or end-of-source decisions.

A source string is read as, in this order:
- an integer (`0`) or `/dev/video*`: a V4L2 device;
- `scheme://...` (http, https, rtsp, rtp, udp, tcp, ...): a network stream; `file://PATH` is PATH;
- an existing directory: every image file in it;
- a pattern with `*`, `?` or `[`: a glob of image files;
- an existing file with an image extension: that one image (repeated when looping);
- any other existing file: a video file.
"""

from __future__ import annotations

import enum
import glob
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from uav_corridor.util.config import param

IMAGE_EXTENSIONS = frozenset({".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp",
                              ".pgm", ".ppm", ".pnm"})


class SourceError(RuntimeError):
    """Base of the frame-source errors."""


class SourceSpecError(SourceError, ValueError):
    """A `source` parameter that names nothing usable (missing file, bad device)."""


class SourceOpenError(SourceError):
    """The source exists but cannot be opened now (retry with back-off)."""


class SourceLostError(SourceError):
    """A live source stopped delivering frames (reopen with back-off)."""


class SourceEndedError(SourceError):
    """A file or image sequence ended and `loop` is off."""


class UnreadableFrameError(SourceError):
    """One image file could not be decoded; the source moves on to the next one."""


class SourceKind(enum.Enum):
    DEVICE = "device"
    STREAM = "stream"
    VIDEO_FILE = "video file"
    IMAGES = "images"

    @property
    def live(self) -> bool:
        """Live sources deliver at their own pace and are reopened when lost."""
        return self in (SourceKind.DEVICE, SourceKind.STREAM)


@dataclass(frozen=True)
class SourceSpec:
    """What to open. `target`: device index or path, URL, file path or glob pattern."""

    kind: SourceKind
    target: str | int

    def describe(self) -> str:
        return f"{self.kind.value} {self.target}"


_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*://")


def parse_source(text: str) -> SourceSpec:
    """The camera_node `source` parameter -> SourceSpec; raises SourceSpecError."""
    source = text.strip()
    if not source:
        raise SourceSpecError("empty source (give a device index, URL, file, directory or glob)")
    if source.isdigit():
        return SourceSpec(SourceKind.DEVICE, int(source))
    if source.startswith("/dev/"):
        return SourceSpec(SourceKind.DEVICE, source)
    if source.startswith("file://"):
        source = source[len("file://"):]
    elif _SCHEME.match(source):
        return SourceSpec(SourceKind.STREAM, source)
    path = Path(source).expanduser()
    if path.is_dir():
        return SourceSpec(SourceKind.IMAGES, str(path))
    if glob.has_magic(str(path)):
        return SourceSpec(SourceKind.IMAGES, str(path))
    if path.is_file():
        kind = SourceKind.IMAGES if path.suffix.lower() in IMAGE_EXTENSIONS else \
            SourceKind.VIDEO_FILE
        return SourceSpec(kind, str(path))
    raise SourceSpecError(f"source '{text}' is not a device, URL, existing file, directory "
                          f"or glob")


def natural_key(path: Path) -> list[object]:
    """Sort key that puts frame_2.png before frame_10.png."""
    return [int(part) if part.isdigit() else part.lower()
            for part in re.split(r"(\d+)", path.name)] + [str(path)]


def list_images(target: str) -> list[Path]:
    """Image files of a directory, a glob or a single file, in natural order."""
    path = Path(target)
    if path.is_dir():
        candidates = [p for p in path.iterdir() if p.is_file()]
    elif glob.has_magic(target):
        candidates = [Path(p) for p in glob.glob(target) if Path(p).is_file()]
    else:
        candidates = [path] if path.is_file() else []
    return sorted((p for p in candidates if p.suffix.lower() in IMAGE_EXTENSIONS),
                  key=natural_key)


class FrameSource(Protocol):
    """What FrameGrabber drives. Only the grabber thread calls these."""

    spec: SourceSpec

    def open(self) -> None: ...

    def read(self) -> np.ndarray: ...

    def close(self) -> None: ...

    def period_s(self, rate_hz: float) -> float | None:
        """Seconds between frames the grabber paces to; None: as fast as the source delivers."""
        ...


@dataclass(frozen=True)
class CaptureOptions:
    """VideoCapture settings: stream timeouts and the size/rate asked of a device (0: its own)."""

    timeout_s: float = param(5.0, "open and read timeout of network streams; a stream silent "
                                  "this long counts as lost", min=0.1, max=600.0, unit="s")
    width: int = param(0, "frame width asked of a V4L2 device (0: its default)", min=0,
                       max=16384, unit="px")
    height: int = param(0, "frame height asked of a V4L2 device (0: its default)", min=0,
                        max=16384, unit="px")
    fps: float = param(0.0, "frame rate asked of a V4L2 device (0: its default)", min=0.0,
                       max=1000.0, unit="Hz")


class CaptureSource:
    """A device, network stream or video file through cv2.VideoCapture."""

    def __init__(self, spec: SourceSpec, loop: bool = True,
                 options: CaptureOptions | None = None) -> None:
        if spec.kind is SourceKind.IMAGES:
            raise SourceSpecError("CaptureSource does not read image sequences")
        self.spec = spec
        self.loop = loop
        self.options = options or CaptureOptions()
        self._cap: cv2.VideoCapture | None = None
        self._file_fps = 0.0

    def open(self) -> None:
        self.close()
        timeout_ms = int(self.options.timeout_s * 1000)
        params = [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, timeout_ms,
                  cv2.CAP_PROP_READ_TIMEOUT_MSEC, timeout_ms]
        if self.spec.kind is SourceKind.DEVICE:
            api = cv2.CAP_V4L2
            for prop, value in ((cv2.CAP_PROP_FRAME_WIDTH, self.options.width),
                                (cv2.CAP_PROP_FRAME_HEIGHT, self.options.height),
                                (cv2.CAP_PROP_FPS, self.options.fps)):
                if value > 0:
                    params += [prop, int(value)]
        else:
            api = cv2.CAP_FFMPEG
        cap = cv2.VideoCapture(self.spec.target, api, params)
        if not cap.isOpened():
            cap.release()
            raise SourceOpenError(f"cannot open {self.spec.describe()}")
        self._cap = cap
        fps = float(cap.get(cv2.CAP_PROP_FPS))
        self._file_fps = fps if math.isfinite(fps) and 0 < fps < 1000 else 0.0

    def read(self) -> np.ndarray:
        if self._cap is None:
            raise SourceLostError(f"{self.spec.describe()} is not open")
        ok, frame = self._cap.read()
        if ok and frame is not None and frame.size:
            return frame
        if self.spec.kind.live:
            raise SourceLostError(f"{self.spec.describe()} stopped delivering frames")
        if not self.loop:
            raise SourceEndedError(f"end of {self.spec.describe()}")
        self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        ok, frame = self._cap.read()
        if not ok or frame is None or not frame.size:
            raise SourceLostError(f"cannot rewind {self.spec.describe()}")
        return frame

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def period_s(self, rate_hz: float) -> float | None:
        if self.spec.kind.live:
            return None
        if rate_hz > 0:
            return 1.0 / rate_hz
        return 1.0 / self._file_fps if self._file_fps > 0 else 1.0 / 30.0


class ImageSequenceSource:
    """Image files of a directory or glob in natural order, re-listed at each pass."""

    def __init__(self, spec: SourceSpec, loop: bool = True) -> None:
        if spec.kind is not SourceKind.IMAGES:
            raise SourceSpecError("ImageSequenceSource reads image sequences only")
        self.spec = spec
        self.loop = loop
        self._paths: list[Path] = []
        self._index = 0
        self._decoded_this_pass = 0

    @property
    def paths(self) -> tuple[Path, ...]:
        return tuple(self._paths)

    def open(self) -> None:
        self._paths = list_images(str(self.spec.target))
        if not self._paths:
            raise SourceOpenError(f"no image files in {self.spec.describe()}")
        self._index = 0
        self._decoded_this_pass = 0

    def read(self) -> np.ndarray:
        if self._index >= len(self._paths):
            self._end_of_pass()
        path = self._paths[self._index]
        self._index += 1
        image = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if image is None or not image.size:
            raise UnreadableFrameError(f"cannot decode image {path}")
        self._decoded_this_pass += 1
        return image

    def _end_of_pass(self) -> None:
        if self._decoded_this_pass == 0:
            raise SourceOpenError(f"none of the files in {self.spec.describe()} can be decoded")
        if not self.loop:
            raise SourceEndedError(f"end of {self.spec.describe()} ({len(self._paths)} files)")
        self.open()  # files may have been added or removed since the last pass

    def close(self) -> None:
        self._paths = []
        self._index = 0

    def period_s(self, rate_hz: float) -> float | None:
        return 1.0 / rate_hz if rate_hz > 0 else 1.0 / 30.0


def open_source(spec: SourceSpec, loop: bool = True,
                options: CaptureOptions | None = None) -> FrameSource:
    """The FrameSource for a spec (not opened yet: FrameGrabber opens it in its thread)."""
    if spec.kind is SourceKind.IMAGES:
        return ImageSequenceSource(spec, loop)
    return CaptureSource(spec, loop, options)
