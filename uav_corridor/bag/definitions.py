"""ROS 2 message types at run time: names, Python classes, full .msg definitions, type hashes.

The schema of an MCAP channel in the `ros2` profile is the type's .msg text followed by the
text of every type it depends on, each introduced by a line of 80 `=` and `MSG: pkg/Type`
(the layout rosbag2's MCAP storage plugin writes, which Foxglove and mcap-ros2-support parse).
No installed library builds that text from the installed .msg files (rosbag2 does it in C++),
so it is built here: each dependency appears once, in depth-first order, dependencies of one
type sorted by name, exactly like rosbag2's `MessageDefinitionCache`.

The .msg files are found through the ament resource index: `$AMENT_PREFIX_PATH` when it is
set (a sourced ROS install), else the install prefixes of the running interpreter and of the
interface package's Python module (the PyPI wheels install the index under the venv prefix).
"""

from __future__ import annotations

import importlib
import json
import os
import re
import sys
from functools import cache
from pathlib import Path
from typing import Any

from uav_corridor.bag.errors import DefinitionNotFoundError, UnknownMessageTypeError

#: "pkg/Type" or "pkg/msg/Type" (also srv/action namespaces).
_TYPE_NAME_RE = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg|srv|action)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
#: Field types that are not messages (bounded strings are `string<=N`).
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})
#: The separator line rosbag2 writes before each dependency.
SEPARATOR = "=" * 80
HEADER_TYPE = "std_msgs/Header"


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """"pkg/msg/Type" or "pkg/Type" -> (pkg, namespace, Type); namespace defaults to msg."""
    match = _TYPE_NAME_RE.match(type_name)
    if match is None:
        raise UnknownMessageTypeError(
            f"'{type_name}' is not a ROS 2 type name (expected pkg/msg/Type)")
    package, namespace, name = match.groups()
    return package, namespace or "msg", name


def normalize_type_name(type_name: str) -> str:
    """The full name rosbag2 and the ROS graph use: "pkg/msg/Type"."""
    package, namespace, name = split_type_name(type_name)
    return f"{package}/{namespace}/{name}"


def type_name_of(message_or_class: Any) -> str:
    """"pkg/msg/Type" of a generated message class or instance."""
    cls = message_or_class if isinstance(message_or_class, type) else type(message_or_class)
    parts = cls.__module__.split(".")
    if len(parts) < 2 or parts[1] not in ("msg", "srv", "action"):
        raise UnknownMessageTypeError(f"{cls!r} is not a generated ROS 2 message class")
    return f"{parts[0]}/{parts[1]}/{cls.__name__}"


@cache
def message_class(type_name: str) -> type:
    """The generated Python class of a type name, imported on first use."""
    package, namespace, name = split_type_name(type_name)
    try:
        module = importlib.import_module(f"{package}.{namespace}")
        cls = getattr(module, name)
    except (ImportError, AttributeError):
        raise UnknownMessageTypeError(
            f"message type '{type_name}' is not installed (no {package}.{namespace}.{name})"
        ) from None
    return cls


def has_header(cls: type) -> bool:
    """Whether the type's first field is a std_msgs/Header (its stamp is the publish time)."""
    fields = cls.get_fields_and_field_types()  # type: ignore[attr-defined]
    return bool(fields) and next(iter(fields.values())) == HEADER_TYPE


def _candidate_prefixes(package: str) -> list[Path]:
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    try:
        module = importlib.import_module(package)
        # <prefix>/lib/pythonX.Y/site-packages/<package>/__init__.py
        prefixes.append(Path(module.__file__ or "").resolve().parents[4])
    except (ImportError, IndexError, TypeError):
        pass
    return prefixes


@cache
def package_share_dir(package: str) -> Path:
    """The share directory of an interface package, found through the ament resource index."""
    for prefix in _candidate_prefixes(package):
        marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / package
        if marker.exists():
            return prefix / "share" / package
    raise DefinitionNotFoundError(
        f"package '{package}' is not in the ament index (AMENT_PREFIX_PATH or "
        f"{sys.prefix}/share/ament_index)")


@cache
def _msg_text(type_name: str) -> str:
    package, namespace, name = split_type_name(type_name)
    path = package_share_dir(package) / namespace / f"{name}.msg"
    try:
        return path.read_text()
    except OSError:
        raise DefinitionNotFoundError(f"no .msg definition for '{type_name}' ({path})") from None


def field_dependencies(msg_text: str, package: str) -> list[str]:
    """The message types a .msg text uses, as written ("pkg/Type"), sorted and unique.

    Unqualified names refer to the same package (the .msg rule). Constants, comments and
    primitive fields are skipped.
    """
    deps: set[str] = set()
    for line in msg_text.splitlines():
        code = line.split("#", 1)[0].strip()
        if not code:
            continue
        field_type = code.split()[0]
        field_type = field_type.split("[", 1)[0].split("<=", 1)[0]
        if field_type in PRIMITIVE_TYPES:
            continue
        if "/" not in field_type:
            field_type = f"{package}/{field_type}"
        deps.add(field_type)
    return sorted(deps)


@cache
def message_definition(type_name: str) -> str:
    """The full `ros2msg` schema text of a type: its .msg plus all dependencies (see module)."""
    seen: set[str] = set()

    def expand(name: str, depth: int) -> str:
        if depth > 50:
            raise DefinitionNotFoundError(f"definition of '{type_name}' recurses too deep")
        text = _msg_text(name)
        out = text
        for dep in field_dependencies(text, split_type_name(name)[0]):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + expand(dep, depth + 1)
        return out

    full = normalize_type_name(type_name)
    try:
        return expand(full, 0)
    except DefinitionNotFoundError:
        known = _typestore_definition(full)
        if known is None:
            raise
        return known


def _typestore_definition(type_name: str) -> str | None:
    """A type that is not installed here (tf2_msgs: no PyPI wheel) but that `rosbags`' Jazzy
    type store knows: its generated definition (same layout, no comments), else None."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    if type_name not in store.types:
        return None
    return str(store.generate_msgdef(type_name, ros_version=2)[0])


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of a type from the package's generated .json ("" if unknown)."""
    full = normalize_type_name(type_name)
    package, namespace, name = split_type_name(full)
    try:
        path = package_share_dir(package) / namespace / f"{name}.json"
        hashes = json.loads(path.read_text()).get("type_hashes", [])
    except (OSError, ValueError, DefinitionNotFoundError):
        if _typestore_definition(full) is None:
            return ""
        from rosbags.typesys import Stores, get_typestore

        return str(get_typestore(Stores.ROS2_JAZZY).hash_rihs01(full))
    for entry in hashes:
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
