"""The tools that read bags take sqlite3 and message-compressed bags like MCAP ones: the
sample flight converted with rosbags gives the same flight log, the same `estimate --bag`
output, and `bag play` publishes it (counts and values)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from uav_corridor.bag import definitions
from uav_corridor.bag.reader import BagReader
from uav_corridor.ros.bag_player import BagPlayer
from uav_corridor.ros.flightlog import read_flight
from uav_corridor.ros.testing import node_parameters
from uav_corridor.sim.config import SimConfig
from uav_corridor.util.paths import bags_dir

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = bags_dir() / "corridor_flight.mcap"
pytestmark = pytest.mark.skipif(not SAMPLE.exists(), reason=f"{SAMPLE} not generated")


def convert(source: Path, target: Path, storage: str, compression: str = "") -> Path:
    """`source` rewritten by rosbags into the bag directory `target` (raw CDR copied)."""
    reader = BagReader(source)
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    writer = Writer(target, version=9, storage_plugin=plugin)
    if compression:
        writer.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with writer:
        connections: dict[str, Any] = {}
        for topic in reader.summary().topics:
            connections[topic.name] = writer.add_connection(
                topic.name, topic.type_name, msgdef=definitions.message_definition(
                    topic.type_name), rihs01=definitions.type_hash(topic.type_name))
        for raw in reader.messages():
            writer.write(connections[raw.topic], raw.log_time_ns, raw.data)
    return target


@pytest.fixture(scope="module")
def sqlite_sample(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return convert(SAMPLE, tmp_path_factory.mktemp("storages") / "sample_db3", "sqlite3",
                   "message")


def test_the_flight_log_of_a_sqlite3_bag_is_the_mcap_one(sqlite_sample: Path) -> None:
    corridor = SimConfig().corridor.geometry()
    ours = read_flight(SAMPLE, corridor, image_every_s=5.0).log
    theirs = read_flight(sqlite_sample, corridor, image_every_s=5.0).log
    for name in ("truth_position", "estimate_position", "commands"):
        a, b = getattr(ours, name), getattr(theirs, name)
        assert len(a.t_s) > 100
        np.testing.assert_array_equal(a.t_s, b.t_s)
        np.testing.assert_array_equal(a.values, b.values)
    assert ours.phases == theirs.phases


@pytest.mark.slow
def test_estimate_over_a_sqlite3_bag_matches_the_mcap_bag(sqlite_sample: Path) -> None:
    def rows(bag: Path) -> list[dict[str, Any]]:
        result = subprocess.run([sys.executable, "-m", "uav_corridor", "estimate", "--bag",
                                 str(bag), "--json"], capture_output=True, text=True,
                                cwd=ROOT, timeout=300)
        assert result.returncode == 0, result.stderr
        return [json.loads(line) for line in result.stdout.splitlines()]

    mcap_rows, db3_rows = rows(SAMPLE), rows(sqlite_sample)
    assert len(mcap_rows) > 100
    def results(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
        # the image name holds the bag's name, "ms" the compute time: the rest must agree
        return [{k: v for k, v in r.items() if k not in ("image", "ms")} for r in rows]

    assert [r["image"].split("@")[1] for r in db3_rows] == [
        r["image"].split("@")[1] for r in mcap_rows]
    assert results(db3_rows) == results(mcap_rows)


@pytest.mark.parametrize(("storage", "compression"), [("sqlite3", ""), ("sqlite3", "message"),
                                                      ("mcap", "message"), ("mcap", "file")])
def test_bag_play_publishes_other_storages(executor: Any, spin_until: Any, tmp_path: Path,
                                           storage: str, compression: str) -> None:
    bag = convert(SAMPLE, tmp_path / "bag", storage, compression)
    expected = [m.message for m in BagReader(SAMPLE).read(["/mocap/uav/pose"])]
    sink = Node("storage_sink", context=executor.context)
    executor.add_node(sink)
    got: list[PoseStamped] = []
    sink.create_subscription(PoseStamped, "/mocap/uav/pose", got.append,
                             QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), rate=0.0, delay_s=1.0, exit_when_done=False,
        topics=["/mocap/uav/pose"], reliability_override="reliable"))
    executor.add_node(player)
    assert spin_until(lambda: player.finished.is_set() and len(got) >= len(expected), 60)
    assert player.completed and not player.problems
    assert got == expected
