"""ament_python build script: `colcon build` on a full ROS 2 install, `pip install -e .` here."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uav_corridor"

# One console script per node (ros2 run uav_corridor <node>); kept equal to
# uav_corridor.nodes.NODES by test/test_package.py.
NODES = (
    "camera_node",
    "vanishing_point_node",
    "corridor_pose_node",
    "visual_odometry_node",
    "mocap_bridge",
    "velocity_observer",
    "position_controller",
    "radio_bridge",
    "mission_node",
    "sim_node",
    "bag_recorder",
    "bag_player",
    "foxglove_bridge",
)

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/graphs", glob("config/graphs/*.yaml")),
        (f"share/{PACKAGE}/config/platforms", glob("config/platforms/*.yaml")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/bags", glob("bags/*.mcap")),
    ],
    package_data={PACKAGE: ["py.typed"]},
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="uav_corridor developers",
    maintainer_email="uav-corridor@example.org",
    description="Corridor flight for a small multirotor: vision, mocap, estimation, control, "
    "radio and a PyBullet simulator as a ROS 2 node graph.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "uav-corridor = uav_corridor.cli.main:main",
            *(f"{node} = uav_corridor.ros.{node}:main" for node in NODES),
        ],
    },
)
