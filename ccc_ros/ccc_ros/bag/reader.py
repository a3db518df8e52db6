"""Reading rosbag2 bags (ours or any Jazzy one) into Python objects without rclpy."""
from __future__ import annotations

from pathlib import Path
from typing import Iterator

from rosbags.rosbag2 import Reader

from .types import typestore
from .writer import BagError


def open_bag(path: str | Path) -> Reader:
    """An opened rosbags Reader, or BagError naming what is wrong with the folder."""
    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a bag folder")
    if not (path / "metadata.yaml").exists():
        raise BagError(f"{path}: no metadata.yaml (a recorder that was killed? run 'ccc bag reindex {path}')")
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises several types; report them all the same way
        hint = f"; if its recorder was killed, run 'ccc bag reindex {path}'" if "magic" in str(exc).lower() else ""
        raise BagError(f"{path}: cannot open bag ({exc}){hint}") from None
    return reader


def read_messages(path: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, object]]:
    """(topic, log_time_ns, message) for every message, in log-time order."""
    store = typestore()
    reader = open_bag(path)
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, timestamp, raw in reader.messages(connections=conns):
            try:
                msg = store.deserialize_cdr(raw, conn.msgtype)
            except Exception as exc:  # noqa: BLE001
                raise BagError(f"{path}: topic {conn.topic}: cannot decode a {conn.msgtype} ({exc})") from None
            yield conn.topic, timestamp, msg
    finally:
        reader.close()


def stamp_s(stamp) -> float:
    """Seconds of a builtin_interfaces/Time read by rosbags."""
    return stamp.sec + stamp.nanosec * 1e-9
