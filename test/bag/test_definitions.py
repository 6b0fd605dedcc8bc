"""Type names, message classes and the full ros2msg definitions rosbag2 writes."""

from __future__ import annotations

import re

import pytest
from hypothesis import given
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import DefinitionNotFoundError, UnknownMessageTypeError
from uav_corridor.tools.samples.messages import project_messages

PROJECT_TYPES = sorted({definitions.type_name_of(m) for m in project_messages(0, 0).values()})


@pytest.mark.parametrize(("name", "full"), [
    ("sensor_msgs/msg/Image", "sensor_msgs/msg/Image"),
    ("sensor_msgs/Image", "sensor_msgs/msg/Image"),
    ("std_srvs/srv/Trigger", "std_srvs/srv/Trigger"),
])
def test_normalize_type_name(name: str, full: str) -> None:
    assert definitions.normalize_type_name(name) == full


@pytest.mark.parametrize("bad", ["", "Image", "sensor_msgs/", "a/b/c/d", "1pkg/msg/X",
                                 "sensor_msgs/foo/Image"])
def test_bad_type_names_are_rejected(bad: str) -> None:
    with pytest.raises(UnknownMessageTypeError, match="not a ROS 2 type name"):
        definitions.split_type_name(bad)


@given(st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True),
       st.from_regex(r"[A-Z][A-Za-z0-9]{0,10}", fullmatch=True))
def test_type_names_round_trip(package: str, name: str) -> None:
    full = definitions.normalize_type_name(f"{package}/{name}")
    assert full == f"{package}/msg/{name}"
    assert definitions.split_type_name(full) == (package, "msg", name)


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_class_and_name_round_trip(type_name: str) -> None:
    cls = definitions.message_class(type_name)
    assert definitions.type_name_of(cls) == type_name
    assert definitions.type_name_of(cls()) == type_name


def test_unknown_type_is_a_clear_error() -> None:
    with pytest.raises(UnknownMessageTypeError, match="not installed"):
        definitions.message_class("no_such_msgs/msg/Thing")
    with pytest.raises(DefinitionNotFoundError, match="ament index"):
        definitions.message_definition("no_such_msgs/msg/Thing")


def test_share_dir_is_found_through_the_ament_index() -> None:
    share = definitions.package_share_dir("sensor_msgs")
    assert (share / "msg" / "Image.msg").is_file()
    index = share.parent / "ament_index" / "resource_index" / "packages" / "sensor_msgs"
    assert index.exists()


def test_image_definition_has_every_dependency_once_in_rosbag2_layout() -> None:
    text = definitions.message_definition("sensor_msgs/msg/Image")
    assert text.startswith(definitions._msg_text("sensor_msgs/msg/Image"))
    sections = re.findall(r"^={80}\nMSG: (\S+)$", text, flags=re.MULTILINE)
    assert sections == ["std_msgs/Header", "builtin_interfaces/Time"]


def test_dependencies_are_depth_first_and_unique() -> None:
    text = definitions.message_definition("nav_msgs/msg/Odometry")
    sections = re.findall(r"^MSG: (\S+)$", text, flags=re.MULTILINE)
    assert len(sections) == len(set(sections))
    # depth first: PoseWithCovariance is followed by its own dependency Pose; all are there.
    assert sections[:2] == ["geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose"]
    assert {"std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Twist",
            "geometry_msgs/Vector3", "geometry_msgs/Quaternion"} <= set(sections)


@pytest.mark.parametrize(("text", "deps"), [
    ("Header header\nuint8[] data\n", ["pkg/Header"]),
    ("# comment Foo\nstring<=5 name  # Bar x\nint32 X=3\n", []),
    ("geometry_msgs/Point[<=3] pts\nPoint[] local\n",
     ["geometry_msgs/Point", "pkg/Point"]),
    ("  builtin_interfaces/Time stamp\nwstring w\n", ["builtin_interfaces/Time"]),
])
def test_field_dependencies(text: str, deps: list[str]) -> None:
    assert definitions.field_dependencies(text, "pkg") == deps


@pytest.mark.parametrize("type_name", PROJECT_TYPES)
def test_definitions_parse_with_mcap_ros2(type_name: str) -> None:
    """The independent decoder understands every schema we write."""
    decoders = generate_dynamic(type_name, definitions.message_definition(type_name))
    assert type_name in decoders


@pytest.mark.parametrize(("type_name", "stamped"), [
    ("sensor_msgs/msg/Image", True), ("geometry_msgs/msg/PoseStamped", True),
    ("visualization_msgs/msg/MarkerArray", False), ("rosgraph_msgs/msg/Clock", False),
    ("std_msgs/msg/String", False)])
def test_has_header(type_name: str, stamped: bool) -> None:
    assert definitions.has_header(definitions.message_class(type_name)) is stamped


def test_type_hash_from_the_generated_description() -> None:
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", definitions.type_hash("sensor_msgs/msg/Image"))
    assert definitions.type_hash("no_such_msgs/msg/Thing") == ""
