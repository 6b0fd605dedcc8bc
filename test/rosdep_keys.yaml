# rosdep keys package.xml may use, copied from ros/rosdistro at commit 8468e88ccd
# (2026-08-22): `python_yaml` holds the debian and ubuntu rules of each key as
# rosdep/python.yaml has them; `jazzy_packages` the ROS packages of jazzy/distribution.yaml
# (repository, release version) the package depends on. test/test_package.py checks
# package.xml against this list and every imported module against `modules`.
# To refresh: look the key up in rosdep/python.yaml (or jazzy/distribution.yaml) of
# ros/rosdistro and copy its entry here.
python_yaml:
  python3-numpy:
    debian: [python3-numpy]
    ubuntu: [python3-numpy]
  python3-scipy:
    debian: [python3-scipy]
    ubuntu: [python3-scipy]
  python3-opencv:
    debian: [python3-opencv]
    ubuntu: [python3-opencv]
  python3-yaml:
    debian: [python3-yaml]
    ubuntu: [python3-yaml]
  python3-matplotlib:
    debian: [python3-matplotlib]
    ubuntu: [python3-matplotlib]
  python3-psutil:
    debian: [python3-psutil]
    ubuntu: [python3-psutil]
  python3-filterpy-pip:
    '*':
      pip:
        packages: [filterpy]
  python3-pymavlink-pip:
    debian:
      pip:
        packages: [pymavlink]
    ubuntu:
      pip:
        packages: [pymavlink]
  python3-pybullet-pip:
    debian:
      pip:
        packages: [pybullet]
    ubuntu:
      pip:
        packages: [pybullet]
  python3-rosbags-pip:
    debian:
      pip:
        packages: [rosbags]
    ubuntu:
      pip:
        packages: [rosbags]
  mcap-ros2-support:
    debian:
      pip:
        packages: [mcap-ros2-support]
    ubuntu:
      pip:
        packages: [mcap-ros2-support]
  python3-pytest:
    debian: [python3-pytest]
    ubuntu: [python3-pytest]
  python3-pytest-timeout:
    debian: [python3-pytest-timeout]
    ubuntu: [python3-pytest-timeout]
  python3-hypothesis:
    debian: [python3-hypothesis]
    ubuntu: [python3-hypothesis]
  python3-websocket:
    debian: [python3-websocket]
    ubuntu: [python3-websocket]
jazzy_packages:
  rclpy: [rclpy, 7.1.11-1]
  builtin_interfaces: [rcl_interfaces, 2.0.4-1]
  rcl_interfaces: [rcl_interfaces, 2.0.4-1]
  std_msgs: [common_interfaces, 5.3.8-1]
  sensor_msgs: [common_interfaces, 5.3.8-1]
  geometry_msgs: [common_interfaces, 5.3.8-1]
  nav_msgs: [common_interfaces, 5.3.8-1]
  visualization_msgs: [common_interfaces, 5.3.8-1]
  diagnostic_msgs: [common_interfaces, 5.3.8-1]
  rosgraph_msgs: [rcl_interfaces, 2.0.4-1]
  std_srvs: [common_interfaces, 5.3.8-1]
  ament_index_python: [ament_index, 1.8.4-1]
# What provides each third-party module the code imports: a key above, or `null` when no
# rosdep key exists (then package.xml says so in a comment and README.md's install notes
# give the pip command). mcap, zstandard and lz4 have no key of their own: they are pip
# dependencies of mcap-ros2-support (mcap requires lz4 and zstandard).
modules:
  numpy: python3-numpy
  scipy: python3-scipy
  cv2: python3-opencv
  yaml: python3-yaml
  matplotlib: python3-matplotlib
  psutil: python3-psutil
  filterpy: python3-filterpy-pip
  pymavlink: python3-pymavlink-pip
  pybullet: python3-pybullet-pip
  rosbags: python3-rosbags-pip
  mcap: mcap-ros2-support
  mcap_ros2: mcap-ros2-support
  zstandard: mcap-ros2-support
  lz4: mcap-ros2-support
  foxglove: null  # foxglove-sdk (PyPI); jazzy's foxglove_bridge package is the C++ bridge
  pytest: python3-pytest
  hypothesis: python3-hypothesis
  websocket: python3-websocket  # websocket-client
