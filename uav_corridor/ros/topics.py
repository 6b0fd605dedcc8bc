"""Default topic and service names of the graph (all remappable with `-r from:=to`).

Names are relative, so that `-r __ns:=/uav1` moves a node's whole interface into a
namespace; only /clock and /diagnostics are global, as ROS tools expect them there.
docs/ARCHITECTURE.md has the full table: type, QoS, rate, frame, publisher, subscribers.
"""

from __future__ import annotations

CLOCK = "/clock"
DIAGNOSTICS = "/diagnostics"

# camera_node (and sim_node's optional direct camera output under /sim/camera/...)
CAMERA_IMAGE = "camera/image_raw"  # sensor_msgs/Image
CAMERA_INFO = "camera/camera_info"  # sensor_msgs/CameraInfo

# vanishing_point_node
SEGMENTS = "vision/segments"  # sensor_msgs/PointCloud2, layout in conversions/vision.py
SEGMENT_MARKERS = "vision/segment_markers"  # visualization_msgs/MarkerArray (display only)
VANISHING_POINT = "vision/vanishing_point"  # geometry_msgs/PointStamped, pixels
ROTATION = "vision/rotation"  # geometry_msgs/QuaternionStamped, R_c_from_k
DEBUG_IMAGE = "vision/debug_image"  # sensor_msgs/Image, overlay at a lower rate

# corridor_pose_node
CORRIDOR_POSE = "vision/corridor_pose"  # geometry_msgs/PoseStamped, frame "corridor"
CORRIDOR_OFFSET = "vision/corridor_offset"  # geometry_msgs/Vector3Stamped (y = y_r, z = z_r)
PRINCIPAL_LINES = "vision/principal_lines"  # visualization_msgs/MarkerArray

# visual_odometry_node
VISION_ODOMETRY = "vision/odometry"  # nav_msgs/Odometry, frame "corridor" -> base_link

# mocap_bridge


def mocap_pose(object_name: str) -> str:
    """geometry_msgs/PoseStamped of one tracked object, frame "world"."""
    return f"mocap/{object_name}/pose"


# velocity_observer
ODOMETRY = "state/odometry"  # nav_msgs/Odometry, world -> base_link
VELOCITY_FD = "state/velocity_fd"  # geometry_msgs/TwistStamped, world frame, comparison only

# position_controller
COMMAND = "cmd/attitude_thrust"  # sensor_msgs/Joy, layout in conversions.command.COMMAND_AXES
GOAL = "controller/goal"  # geometry_msgs/PoseStamped, hover target in "world"
PATH = "controller/path"  # nav_msgs/Path, waypoints in "world"
CONTROLLER_PHASE = "controller/phase"  # std_msgs/String, latched
CONTROLLER_SETPOINT = "controller/setpoint"  # geometry_msgs/PoseStamped, the reference, world
SRV_ARM = "controller/arm"  # std_srvs/SetBool
SRV_TAKEOFF = "controller/takeoff"  # std_srvs/Trigger
SRV_LAND = "controller/land"  # std_srvs/Trigger
SRV_FOLLOW_CORRIDOR = "controller/follow_corridor"  # std_srvs/Trigger

# radio_bridge
VEHICLE_ARMING = "vehicle/arming"  # std_msgs/String, latched: control.arming.VehicleArming

# mission_node
MISSION_PHASE = "mission/phase"  # std_msgs/String, latched: "<phase>" or "failed: <reason>"

# sim_node
SIM_GROUND_TRUTH = "sim/ground_truth"  # nav_msgs/Odometry, world -> base_link
SIM_CAMERA_IMAGE = "sim/camera/image_raw"
SIM_CAMERA_INFO = "sim/camera/camera_info"
SIM_CONTACT = "sim/contact"  # geometry_msgs/PointStamped, one per new contact, "world"
SRV_SIM_RESET = "sim/reset"  # std_srvs/Trigger
