"""The sqlite3 storage (`.db3`, rosbag2's default up to Iron), read with `rosbags`.

rosbags (pure Python) knows every sqlite3 schema rosbag2 has written (versions 1 to 4:
QoS per topic from version 2, type hashes and message definitions from version 4) and
parses the QoS of metadata versions 4 to 9; this module only turns its connections into
`ChannelInfo` (QoS back to the channel's YAML string) and its rows into `RawMessage`. The
per-topic first and last times come from one aggregate query on rosbags' own read-only
connection. sqlite3 keeps no publish time: it is the log (receive) time here.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml
from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinitionFormat
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

from uav_corridor.bag.errors import BagFormatError
from uav_corridor.bag.records import ChannelInfo, RawMessage, Tally

_SCHEMA_ENCODINGS = {MessageDefinitionFormat.MSG: "ros2msg",
                     MessageDefinitionFormat.IDL: "ros2idl", MessageDefinitionFormat.NONE: ""}
#: What an unreadable database raises: rosbags' ReaderError, and apsw's own error hierarchy
#: (apsw.Error, an Exception; apsw is rosbags' sqlite binding, not imported here).
_ERRORS: tuple[type[BaseException], ...] = (ReaderError, Exception)


def _qos_yaml(connection: Connection) -> str:
    ext = connection.ext
    if not isinstance(ext, ConnectionExtRosbag2) or not ext.offered_qos_profiles:
        return ""
    profiles = [{
        "history": q.history.name.lower(), "depth": int(q.depth),
        "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
        "deadline": {"sec": q.deadline.sec, "nsec": q.deadline.nsec},
        "lifespan": {"sec": q.lifespan.sec, "nsec": q.lifespan.nsec},
        "liveliness": q.liveliness.name.lower(),
        "liveliness_lease_duration": {"sec": q.liveliness_lease_duration.sec,
                                      "nsec": q.liveliness_lease_duration.nsec},
        "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
        for q in ext.offered_qos_profiles]
    return yaml.safe_dump(profiles, sort_keys=False)


def _channel(connection: Connection) -> ChannelInfo:
    ext = connection.ext
    encoding = ext.serialization_format if isinstance(ext, ConnectionExtRosbag2) else ""
    return ChannelInfo(connection.id, connection.topic, connection.msgtype,
                       _SCHEMA_ENCODINGS.get(connection.msgdef.format, ""), encoding,
                       _qos_yaml(connection), connection.digest)


class SqliteFile:
    """One `.db3` file, opened read-only for the life of the object."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._reader = Sqlite3Reader(path)
        try:
            self._reader.open()
        except _ERRORS as exc:
            raise BagFormatError(f"'{path}' is not a readable rosbag2 sqlite3 file: "
                                 f"{exc}") from None
        self.channels = {c.id: _channel(c) for c in self._reader.connections}

    def summarise(self, tally: Tally) -> list[str]:
        """Add this file's topics and counts to `tally`; returns the problems found."""
        tally.profile = tally.profile or "rosbag2 sqlite3"
        try:
            rows: Any = self._reader.dbconn.execute(  # type: ignore[union-attr]
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages "
                "GROUP BY topic_id")
            spans = {int(cid): (int(n), int(lo), int(hi)) for cid, n, lo, hi in rows}
        except _ERRORS as exc:
            return [f"{self.path.name}: the messages table is unreadable ({exc})"]
        for cid, info in self.channels.items():
            tally.channels.setdefault(info.topic, info)
            count, first, last = spans.get(cid, (0, 0, 0))
            tally.add(info.topic, count, first, last)
        return []

    def messages(self, problems: list[str]) -> Iterator[RawMessage]:
        """Every message in log-time order; a read error ends the file (one problem)."""
        connections = list(self._reader.connections)
        try:
            for connection, log_ns, data in self._reader.messages(connections):
                yield RawMessage(self.channels[connection.id], bytes(data), log_ns, log_ns)
        except _ERRORS as exc:
            problems.append(f"{self.path.name}: unreadable rows ({type(exc).__name__}: {exc}); "
                            "the rest of the file is lost")

    def close(self) -> None:
        self._reader.close()
