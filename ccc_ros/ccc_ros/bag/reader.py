"""Reading rosbag2 bags (ours or any Jazzy one) into Python objects without rclpy."""
from __future__ import annotations

from pathlib import Path
from typing import Iterator

from rosbags.rosbag2 import Reader

from .types import typestore
from .writer import SIM_TIME_OFFSET_KEY, BagError


def sim_time_offset_ns(path: str | Path) -> int:
    """How far a ccc sim bag's log time is ahead of the sim time its nodes ran on (its scenario's start_time, from
    the metadata's custom_data); 0 for any other bag."""
    import yaml
    try:
        meta = yaml.safe_load((Path(path) / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return int((meta.get("custom_data") or {}).get(SIM_TIME_OFFSET_KEY, 0))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise BagError(f"{path}: metadata.yaml: custom_data {SIM_TIME_OFFSET_KEY} unreadable ({exc})") from None


def _check_folder(path: Path) -> None:
    """BagError for a path that is not a bag folder or has no metadata (before rosbags says it less clearly)."""
    if not path.is_dir():
        raise BagError(f"{path}: not a bag folder")
    if not (path / "metadata.yaml").exists():
        raise BagError(f"{path}: no metadata.yaml (a recorder that was killed? run 'ccc bag reindex {path}')")


def _open_error(path: Path, exc: Exception) -> BagError:
    hint = f"; if its recorder was killed, run 'ccc bag reindex {path}'" if "magic" in str(exc).lower() else ""
    return BagError(f"{path}: cannot open bag ({exc}){hint}")


def open_bag(path: str | Path) -> Reader:
    """An opened rosbags Reader, or BagError naming what is wrong with the folder."""
    path = Path(path)
    _check_folder(path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types; report them all the same way
        raise _open_error(path, exc) from None
    return reader


def read_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, object]]:
    """(topic, log_time_ns, message) for every message, in log-time order.

    Messages are decoded with the definitions stored in the bag itself (so a bag recorded before a message
    changed still reads), falling back to the current ccc_msgs and Jazzy definitions.
    """
    from rosbags.highlevel import AnyReader
    path = Path(path)
    _check_folder(path)
    try:
        reader = AnyReader([path], default_typestore=typestore())
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types; report them all the same way
        raise _open_error(path, exc) from None
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        known = typestore().types
        for c in conns:
            if c.msgtype not in known:
                raise BagError(f"{path}: topic {c.topic}: message type {c.msgtype} is not known "
                               "(neither ccc_msgs nor ROS 2 Jazzy)")
        for conn, timestamp, raw in reader.messages(connections=conns):
            try:
                msg = reader.deserialize(raw, conn.msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(f"{path}: topic {conn.topic}: cannot decode a {conn.msgtype} ({exc})") from None
            yield conn.topic, timestamp, msg
    finally:
        reader.close()


def stamp_s(stamp) -> float:
    """Seconds of a builtin_interfaces/Time read by rosbags."""
    return stamp.sec + stamp.nanosec * 1e-9
