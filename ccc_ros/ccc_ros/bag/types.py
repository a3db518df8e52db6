"""Message types for bags, without rclpy: a rosbags type store with ROS 2 Jazzy's types plus ccc_msgs."""
from __future__ import annotations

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


def message_definition(msgtype: str) -> str:
    """The ros2msg schema text of ``msgtype`` with its dependencies (``MSG:`` blocks), as rosbag2 writes it."""
    return typestore().generate_msgdef(msgtype, ros_version=2)[0]


def type_hash(msgtype: str) -> str:
    """The RIHS01 type-description hash of ``msgtype`` (equal to rosidl's)."""
    return typestore().hash_rihs01(msgtype)
