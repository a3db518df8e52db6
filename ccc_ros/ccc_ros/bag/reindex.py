"""Recover a bag whose recorder died (SIGKILL, power loss): keep every complete chunk, rewrite summary + metadata."""
from __future__ import annotations

import shutil
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .writer import CUSTOM_DATA_RECORD, BagError, BagWriter, load_qos


def recover_messages(mcap_path: Path, custom_data: dict[str, str] | None = None
                     ) -> tuple[dict[int, Schema], dict[int, Channel], list[Message], str | None]:
    """Schemas, channels and messages readable from the start of an MCAP, up to the first damaged record; the
    bag's custom_data record, if any, is copied into ``custom_data``."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    error = None
    with open(mcap_path, "rb") as fh:
        try:
            for record in StreamReader(fh, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata) and record.name == CUSTOM_DATA_RECORD and custom_data is not None:
                    custom_data.update(record.metadata)
        except Exception as exc:  # noqa: BLE001 - a truncated tail ends the readable part, whatever the error
            error = f"{type(exc).__name__}: {exc}"
    return schemas, channels, messages, error


def reindex(bag: str | Path) -> dict:
    """Rewrite ``bag``'s MCAP from what is readable and write metadata.yaml; returns counts and the damage.

    Raises:
        BagError: no .mcap in the folder, or nothing readable in it.
    """
    bag = Path(bag)
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise BagError(f"{bag}: no .mcap file to reindex")
    src = files[0]
    custom: dict[str, str] = {}
    schemas, channels, messages, error = recover_messages(src, custom)
    if not channels:
        raise BagError(f"{src}: no readable channel ({error or 'empty file'})")
    tmp_dir = bag / ".reindex"
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    writer = BagWriter(tmp_dir, file_name=src.name, custom_data=custom)
    for ch in channels.values():
        schema = schemas.get(ch.schema_id)
        if schema is None:
            continue
        writer.add_topic(ch.topic, schema.name, load_qos(ch.metadata.get("offered_qos_profiles")),
                         ch.metadata.get("topic_type_hash") or None)
    by_topic = {ch.id: ch.topic for ch in channels.values()}
    for m in sorted(messages, key=lambda m: m.log_time):
        topic = by_topic.get(m.channel_id)
        if topic in writer.topics:
            writer.write(topic, m.log_time, m.data, m.publish_time)
    writer.close()
    src.unlink()
    writer.mcap_path.replace(src)
    (tmp_dir / "metadata.yaml").replace(bag / "metadata.yaml")
    shutil.rmtree(tmp_dir)
    return {"messages": len(messages), "topics": {t: i["count"] for t, i in writer.topics.items()},
            "damage": error}
