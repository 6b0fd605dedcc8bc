"""uav_corridor: corridor flight for a small multirotor as a ROS 2 node graph.

Sub-packages by concern: `vision`, `estimation`, `control`, `protocols`, `sim`, `bag` and
`graph` are pure Python (no rclpy); `ros` holds the nodes and the message conversions; `cli`
the `uav-corridor` command.
"""

__version__ = "0.1.0"
