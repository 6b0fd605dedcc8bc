<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>uav_corridor</name>
  <version>0.1.0</version>
  <description>
    Corridor flight for a small multirotor as a ROS 2 node graph: single-image corridor pose
    (EDLines, RANSAC vanishing points, principal lines), a Vicon-like motion-capture bridge,
    velocity observer and Kalman filter, a 200 Hz position controller, DSM2/MAVLink radio
    bridge, MCAP recording/replay and a PyBullet simulator of the vehicle and the MOCA room.
  </description>
  <maintainer email="uav-corridor@example.org">uav_corridor developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- rosdep keys of rosdep/python.yaml (ros/rosdistro); test/rosdep_keys.yaml holds the
       entries and test/test_package.py checks every key and every imported module. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-filterpy-pip</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>python3-pybullet-pip</exec_depend>
  <!-- rosbags: the sqlite3 bag storage (uav_corridor/bag/sqlite.py) -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- mcap, zstandard and lz4 have no rosdep key: this one installs mcap-ros2-support with
       pip, which requires mcap, which requires lz4 and zstandard. -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No rosdep key exists for foxglove-sdk (PyPI; the foxglove_bridge node imports it as
       `foxglove`; jazzy's foxglove_bridge package is the separate C++ bridge):
       pip install foxglove-sdk (README.md, "Installing on a ROS 2 machine"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-websocket</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
