"""Messages <-> core types: the one place where ROS messages become core types and back.

One module per message family, one decoder/encoder pair per message type and core type:
decoders are named `<message>_to_<core>` and take the message; encoders are named
`<core>_to_<message>` and take the core value first, then where it goes (its `stamp` and
`frame_id`, or a `header` to copy, unless the value carries its own stamp).

    stamps    builtin_interfaces/Time <-> seconds
    image     sensor_msgs/Image <-> arrays, CameraInfo <-> CameraModel
    pose      geometry_msgs/PoseStamped <-> PoseMeasurement, goals, setpoints, camera pose
    odometry  nav_msgs/Odometry <-> StateEstimate (and the simulator's ground truth)
    vector    geometry_msgs/Vector3Stamped <-> CorridorOffsetMeasurement, TwistStamped
    command   sensor_msgs/Joy <-> AttitudeThrustCommand
    path      nav_msgs/Path <-> waypoints
    vision    PointCloud2 segments, PointStamped VP, QuaternionStamped rotation
    markers   visualization_msgs/MarkerArray for display (segments, principal lines)
    sim       the simulator's contact events

Conversions of outside data raise `errors.MessageConversionError` (a ValueError) with a clear
reason, which the nodes count and log instead of crashing.
"""
