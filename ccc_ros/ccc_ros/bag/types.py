"""Message types for bags, without rclpy: a rosbags type store with ROS 2 Jazzy's types plus ccc_msgs."""
from __future__ import annotations

import re
import struct
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def _ccc_msg_dir() -> Path:
    """The installed ccc_msgs/msg folder, or the source one when the workspace is not built."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory("ccc_msgs")) / "msg"
        if path.is_dir():
            return path
    except Exception:  # noqa: BLE001 - not built / not on the ament path: use the sources
        pass
    return Path(__file__).resolve().parents[3] / "ccc_msgs" / "msg"


@lru_cache(maxsize=1)
def typestore():
    """The type store (cached): Jazzy's standard types and every ccc_msgs message."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(_ccc_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"ccc_msgs/msg/{path.stem}"))
    store.register(types)
    return store


# rosbag2 jazzy's LocalMessageDefinitionSource: a field type is the first word of a line (arrays' [..] cut off);
# dependencies are sorted (std::set), each appended once after a delimiter line and "MSG: <type as written>"
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
               "int64", "uint64", "string"}
_DELIMITER = "=" * 80 + "\n"


def msg_file(msgtype: str) -> Path:
    """The ``.msg`` file of ``msgtype`` (``pkg/msg/Name`` or ``pkg/Name``) in its package's share/<pkg>/msg/.

    Raises:
        FileNotFoundError: the package or its .msg is not installed (the message names both).
    """
    pkg, name = msgtype.split("/")[0], msgtype.split("/")[-1]
    if pkg == "ccc_msgs":
        path = _ccc_msg_dir() / f"{name}.msg"
    else:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
        try:
            path = Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg"
        except PackageNotFoundError:
            raise FileNotFoundError(f"{msgtype}: package {pkg} is not on the ament index") from None
    if not path.is_file():
        raise FileNotFoundError(f"{msgtype}: no {path}")
    return path


@lru_cache(maxsize=None)
def message_definition(msgtype: str) -> str:
    """The ros2msg schema of ``msgtype`` exactly as rosbag2 jazzy writes it: the installed ``.msg`` text (its
    comments carry the units) and, after it, each dependency's ``.msg`` text under a ``MSG:`` delimiter.

    A type whose ``.msg`` is not installed (no ament index entry) falls back to the definition rosbags generates
    from its type store: the same fields, no comments."""
    seen: set[str] = set()

    def full_text(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"{msgtype}: message definitions nest deeper than 50")
        text = msg_file(name).read_text()
        pkg = name.split("/")[0]
        deps = set()
        for m in _FIELD_TYPE.finditer(text):
            t = m.group(1)
            if t not in _PRIMITIVES:
                deps.add(t if "/" in t else f"{pkg}/{t}")
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                text += "\n" + _DELIMITER + f"MSG: {dep}\n" + full_text(dep, depth - 1)
        return text

    try:
        return full_text(msgtype, 50)
    except FileNotFoundError:
        return typestore().generate_msgdef(msgtype, ros_version=2)[0]


def type_hash(msgtype: str) -> str:
    """The RIHS01 type-description hash of ``msgtype`` (equal to rosidl's)."""
    return typestore().hash_rihs01(msgtype)


_STAMP_TYPES = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


@lru_cache(maxsize=None)
def has_leading_stamp(msgtype: str) -> bool:
    """True when ``msgtype``'s first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time`` (rosgraph's
    Clock): its CDR then starts with the stamp, right after the 4-byte encapsulation header."""
    try:
        fields = typestore().fielddefs[msgtype][1]
    except KeyError:
        return False
    return bool(fields) and fields[0][1][1] in _STAMP_TYPES


def leading_stamp_ns(msgtype: str, data: bytes) -> int | None:
    """The header stamp (or Clock time) of a CDR message in ns, without deserialising it; None when the type has
    no leading stamp or the bytes are too short."""
    if len(data) < 12 or not has_leading_stamp(msgtype):
        return None
    sec, nsec = struct.unpack_from("<iI" if data[1] & 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec
