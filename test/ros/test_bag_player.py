"""bag_player: damaged and foreign bags, loop, diagnostics, and the node process."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.writer import BagWriter, WriterOptions
from uav_corridor.ros import qos
from uav_corridor.ros.bag_player import BagPlayer
from uav_corridor.ros.testing import node_parameters
from uav_corridor.tools.samples.messages import pose_message, write_foreign_bag
from uav_corridor.util.health import Level

T0_NS = 1_704_067_200_000_000_000
BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _pose_bag(path: Path, n: int, options: WriterOptions | None = None) -> None:
    with BagWriter(path, options) as writer:
        for i in range(n):
            writer.write_message("/pose", pose_message(i, T0_NS + i * 1_000_000),
                                 T0_NS + i * 1_000_000)


def _start(executor: Any, bag: Path, sink_qos: QoSProfile = BEST_EFFORT, **overrides: Any
           ) -> tuple[BagPlayer, list[Any]]:
    """A /pose sink, then a player of `bag` (rate 0 unless overridden)."""
    sink = Node("player_sink", context=executor.context)
    executor.add_node(sink)
    got: list[Any] = []
    sink.create_subscription(type(pose_message(0, 0)), "/pose", got.append, sink_qos)
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), delay_s=1.0, exit_when_done=False,
        **{"rate": 0.0, **overrides}))
    executor.add_node(player)
    return player, got


def _play(executor: Any, spin_until: Any, bag: Path, sink_qos: QoSProfile = BEST_EFFORT
          ) -> tuple[BagPlayer, list[Any]]:
    player, got = _start(executor, bag, sink_qos)
    assert spin_until(player.finished.is_set, 30)
    spin_until(lambda: False, 0.3)
    return player, got


def test_truncated_bag_plays_what_was_recovered_and_reports_it(
        executor: Any, spin_until: Any, tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    _pose_bag(whole, 400, WriterOptions(chunk_size_bytes=4096))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    recovered = BagReader(cut).summary().message_count
    assert 0 < recovered < 400
    player, got = _play(executor, spin_until, cut, RELIABLE)
    assert player.published == recovered
    # the bag offers the default (reliable) QoS: every message reaches the sink, in time
    assert spin_until(lambda: len(got) >= recovered, 30)
    assert [m.pose.position.x for m in got] == [pose_message(i, 0).pose.position.x
                                                for i in range(recovered)]
    assert player.problems and "truncated" in player.problems[0]
    level, message, _ = player._status(0.0)
    assert level == Level.ERROR and "damaged bag" in message


def test_foreign_types_are_skipped_with_a_warning(executor: Any, spin_until: Any,
                                                  tmp_path: Path) -> None:
    bag = tmp_path / "foreign.mcap"
    write_foreign_bag(bag, rounds=4)
    player, got = _play(executor, spin_until, bag)
    assert [t.source for t in player.playback.topics] == ["/pose"]
    assert len(got) == 4 and player.published == 4
    warnings = player.playback.reader.warnings
    assert len(warnings) == 2 and all("skipping topic" in w for w in warnings)
    assert player.diagnostics.health.counters["topics skipped"] == 2
    assert not player.problems  # skipped types are not damage


def test_loop_plays_the_bag_again(executor: Any, spin_until: Any, tmp_path: Path) -> None:
    bag = tmp_path / "loop.mcap"
    _pose_bag(bag, 5)
    player, got = _start(executor, bag, rate=1.0, loop=True)
    assert spin_until(lambda: len(got) >= 12, 30)
    assert not player.finished.is_set()
    xs = [m.pose.position.x for m in got[:10]]
    assert xs == [pose_message(i % 5, 0).pose.position.x for i in range(10)]


def test_playing_status_on_diagnostics(executor: Any, spin_until: Any, tmp_path: Path) -> None:
    bag = tmp_path / "diag.mcap"
    _pose_bag(bag, 3)
    reports: list[DiagnosticArray] = []
    sink = Node("diag_sink", context=executor.context)
    executor.add_node(sink)
    sink.create_subscription(DiagnosticArray, "/diagnostics", reports.append, qos.DIAGNOSTICS)
    player = BagPlayer(context=executor.context, parameter_overrides=node_parameters(
        "bag_player", bag_path=str(bag), delay_s=0.1, exit_when_done=False))

    def done_reported() -> bool:
        return any(s.name == "bag_player" and s.message == "done" and
                   {kv.key: kv.value for kv in s.values}.get("published") == "3"
                   for r in reports for s in r.status)

    executor.add_node(player)
    assert spin_until(done_reported, 15)


@pytest.mark.slow
def test_player_process_exits_by_itself_at_the_end(node_process: Any, tmp_path: Path,
                                                   spin_until: Any) -> None:
    bag = tmp_path / "exit.mcap"
    _pose_bag(bag, 20)
    proc = node_process("bag_player", "-p", f"bag_path:={bag}", "-p", "delay_s:=0.1")
    assert proc.proc.wait(30) == 0, proc.output()
    assert "played 20 messages" in proc.output()


@pytest.mark.slow
def test_missing_bag_is_one_line_and_exit_2(node_process: Any, tmp_path: Path) -> None:
    proc = node_process("bag_player", "-p", f"bag_path:={tmp_path / 'none.mcap'}")
    assert proc.proc.wait(30) == 2
    out = proc.output()
    assert "no bag at" in out and "Traceback" not in out
