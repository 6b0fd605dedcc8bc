"""Fuzz targets of files from outside: camera_info and graph YAML files, and MCAP bags."""

from __future__ import annotations

import random
import tempfile
from pathlib import Path

from uav_corridor.tools.fuzz.engine import (
    Target,
    mutate_bytes,
    mutate_text,
    require,
)

# --- YAML files --------------------------------------------------------------------------------

class _Scratch:
    """One temporary directory per target, removed by `close`."""

    def __init__(self, prefix: str) -> None:
        self._dir = tempfile.TemporaryDirectory(prefix=f"uav_corridor_fuzz_{prefix}_")
        self.path = Path(self._dir.name)

    def close(self) -> None:
        self._dir.cleanup()


def camera_info_yaml() -> Target:
    """CameraModel.load on damaged camera_info YAML; an accepted model must be usable."""
    import numpy as np

    from uav_corridor.common.camera_model import CameraInfoError, CameraModel
    from uav_corridor.util.paths import config_file

    original = config_file("camera.yaml").read_text()
    scratch = _Scratch("camera")
    path = scratch.path / "camera.yaml"

    def generate(rng: random.Random) -> bytes:
        return mutate_text(original, rng)

    def check(data: bytes) -> None:
        path.write_bytes(data)
        model = CameraModel.load(path)
        pixels = model.undistort_pixels(np.array([[0.0, 0.0], [model.cx, model.cy]]))
        require(bool(np.all(np.isfinite(model.K))), "non-finite K")
        require(pixels.shape == (2, 2), "undistort_pixels shape")

    return Target("vision.CameraModel.load", "vision/camera.py CameraModel.load()", generate,
                  check, (CameraInfoError,), scratch.close)


GRAPH_SEED = """\
graph: fuzz
use_sim_time: true
params_files: [mocap_bridge.yaml]
environment: {RCUTILS_COLORIZED_OUTPUT: "0"}
nodes:
  - node: mocap_bridge
    name: vicon
    namespace: /lab
    parameters: {port: 51001, stream: {latency_s: 0.004}}
    remappings: {mocap/uav/pose: uav/pose}
    restart: on-failure
    max_restarts: 2
  - node: velocity_observer
    params_files: [velocity_observer.yaml]
    required: false
"""


def graph_file() -> Target:
    from uav_corridor.graph.spec import GraphFileError, load_graph
    from uav_corridor.util.paths import config_dir

    scratch = _Scratch("graph")
    path = scratch.path / "graph.yaml"
    import re

    name_ok = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

    def generate(rng: random.Random) -> bytes:
        return mutate_text(GRAPH_SEED, rng)

    def check(data: bytes) -> None:
        path.write_bytes(data)
        spec = load_graph(path, config_dir())
        require(bool(spec.nodes), "graph without nodes accepted")
        for node in spec.nodes:
            require(bool(name_ok.match(node.name)), f"invalid node name {node.name!r} accepted")
            require("\n" not in node.namespace, f"namespace {node.namespace!r} accepted")
            require(all(k and "\0" not in k + v and "=" not in k
                        for k, v in spec.environment.items()),
                    f"environment {spec.environment!r} cannot be passed to a process")

    return Target("graph.load_graph", "graph/spec.py load_graph()", generate, check,
                  (GraphFileError,), scratch.close)


# --- MCAP ------------------------------------------------------------------------------------

def write_small_bag(path: Path, rounds: int = 6) -> list[tuple[str, int]]:
    """A small multi-chunk MCAP bag of project messages; returns (topic, log ns) in order."""
    from uav_corridor.bag.writer import BagWriter, WriterOptions
    from uav_corridor.tools.samples.messages import project_messages

    t0 = 1_704_067_200_000_000_000
    written = []
    skip = {"/camera/image_raw", "/vision/debug_image", "/sim/camera/image_raw"}
    with BagWriter(path, WriterOptions(chunk_size_bytes=1024)) as writer:
        for i in range(rounds):
            for k, (topic, msg) in enumerate(project_messages(i, t0 + i * 10**7).items()):
                if topic in skip:
                    continue
                t_ns = t0 + i * 10**7 + k * 1000
                writer.write_message(topic, msg, t_ns)
                written.append((topic, t_ns))
    return written


def mcap_reader() -> Target:
    """BagReader on truncated, bit-flipped and garbage-overwritten copies of a small bag.

    Properties: nothing but BagError escapes; what is read from a damaged copy was in the
    original (same topic and log time); a copy cut short yields a prefix of the original.
    """
    import logging

    from uav_corridor.bag.errors import BagError
    from uav_corridor.bag.reader import BagReader

    scratch = _Scratch("mcap")
    reader_log = logging.getLogger("uav_corridor.bag.reader")
    level = reader_log.level
    reader_log.setLevel(logging.ERROR)  # skipped-channel warnings are expected by the dozen

    def close() -> None:
        reader_log.setLevel(level)
        scratch.close()

    source = scratch.path / "source.mcap"
    written = write_small_bag(source)
    original = source.read_bytes()
    known = set(written)
    path = scratch.path / "damaged.mcap"

    def generate(rng: random.Random) -> tuple[str, bytes]:
        kind = rng.choice(("truncate", "flip", "garbage", "mutate"))
        data = bytearray(original)
        if kind == "truncate":
            data = data[:rng.randrange(len(data))]
        elif kind == "flip":
            for _ in range(rng.randint(1, 8)):
                p = rng.randrange(len(data))
                data[p] ^= 1 << rng.randrange(8)
        elif kind == "garbage":
            p, n = rng.randrange(len(data)), rng.randint(1, 512)
            data[p:p + n] = rng.randbytes(n)
        else:
            data = bytearray(original[:8] + mutate_bytes(original[8:], rng, len(original) * 2))
        return kind, bytes(data)

    def check(case: tuple[str, bytes]) -> None:
        kind, data = case
        path.write_bytes(data)
        reader = BagReader(path)
        reader.summary()
        got = [(m.topic, m.time_ns) for m in reader.read()]
        require(set(got) <= known, "a message that was never written came out")
        if kind == "truncate":
            require(got == written[:len(got)], "a truncated bag is not a prefix of the original")

    return Target("bag.BagReader", "bag/reader.py BagReader summary()+read()", generate, check,
                  (BagError,), close)


#: every target, in report order
