"""MCAP bags in the rosbag2 layout, written and read with `mcap` / `mcap-ros2-support`.

`definitions` (types, schemas), `qos` (offered_qos_profiles), `writer` (BagWriter), `reader`
(BagReader, read_messages, recovery), `recorder` and `player` (the cores of bag_recorder and
bag_player), `info` (`bag info` text), `cli` (`uav-corridor bag`), `bench` (`bench bag`),
`samples` (messages of every project type), `sample_flight` (regenerates bags/). No node or
executor code outside `cli`, `bench` and `sample_flight`; rclpy is used for serialization and
QoS types only. docs/bags.md describes the format and the recovery rules.
"""
