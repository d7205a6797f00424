"""
Rebuild a readable bag from a recording cut off by SIGKILL, a crash or a full disk.

Such an MCAP file has no summary, no footer and no ``metadata.yaml``, so ordinary readers
refuse it. It is read front to back as a stream; every record that is complete (every
whole chunk, with its CRC checked) is copied into a new MCAP file with an index and a footer,
and a ``metadata.yaml`` with the true counts is written. Reading stops at the first
incomplete or corrupt record: only what sat in the open chunk is lost.

The source is never modified: the recovered bag is a new folder, by default
``<source>_recovered`` beside the source (``<stem>_recovered`` for a bare ``.mcap`` file; for
an ``.mcap`` inside a bag folder, beside that folder, never inside it). The folder is built
under a temporary name and renamed when complete, so a failure (full disk, not an MCAP file)
leaves nothing behind and a retry starts afresh.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.records import Attachment, Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from bistable_sim.bag.errors import BagError
from bistable_sim.bag.paths import atomic_dir
from bistable_sim.bag.reader import MCAP_METADATA_NAME
from bistable_sim.bag.recorder import (
    FileRecord,
    TopicRecord,
    bagfile_information,
    metadata_text,
    write_metadata_yaml,
    writer_library,
)

_MAGIC = b"\x89MCAP0\r\n"

Progress = Callable[[int, int], None]
"""Called as ``progress(done, total)`` in source bytes, after every complete record."""


@dataclass
class FileRecovery:
    """
    What was recovered from one source MCAP file.

    ``complete``: its data section was read to the end (the DataEnd record), so nothing was
    lost even if the summary after it is cut. ``stopped_at``: the byte offset after the last
    complete record read (the file size when complete).
    """

    source: Path
    output: Path
    messages: int = 0
    chunks: int = 0
    complete: bool = False
    stopped_at: int = 0
    source_bytes: int = 0
    stop_reason: str = ""


@dataclass
class RecoverResult:
    """
    The outcome of ``recover_bag``.

    ``dst`` is the recovered bag folder; ``messages`` the messages kept, ``topics`` per topic;
    ``files`` per source file, with the byte offset where reading stopped (``stopped_at``;
    the file's size if it was complete) and why (``stop_reason``, "" if complete).
    """

    src: Path
    dst: Path
    messages: int = 0
    topics: dict[str, int] = field(default_factory=dict)
    files: list[FileRecovery] = field(default_factory=list)

    @property
    def bytes_lost(self) -> int:
        """Return the source bytes after the last complete record, summed over the files."""
        return sum(f.source_bytes - f.stopped_at for f in self.files)

    def as_dict(self) -> dict[str, Any]:
        """Return the result as plain JSON-able data."""
        return {
            "src": str(self.src),
            "dst": str(self.dst),
            "messages": self.messages,
            "topics": dict(self.topics),
            "bytes_lost": self.bytes_lost,
            "files": [
                {
                    "source": str(f.source),
                    "output": str(f.output),
                    "messages": f.messages,
                    "chunks": f.chunks,
                    "complete": f.complete,
                    "stopped_at": f.stopped_at,
                    "source_bytes": f.source_bytes,
                    "stop_reason": f.stop_reason,
                }
                for f in self.files
            ],
        }


def _source_files(src: Path) -> tuple[list[Path], dict[str, Any]]:
    """Return the source's MCAP files in order and its metadata.yaml mapping (empty if none)."""
    if not src.exists():
        raise BagError(f"bag {src} does not exist")
    if src.is_file():
        return [src], {}
    info: dict[str, Any] = {}
    meta = src / "metadata.yaml"
    if meta.is_file():
        try:
            loaded = yaml.safe_load(meta.read_text(encoding="utf-8"))
        except (OSError, yaml.YAMLError):
            loaded = None
        if isinstance(loaded, dict) and isinstance(loaded.get("rosbag2_bagfile_information"), dict):
            info = loaded["rosbag2_bagfile_information"]
    # metadata.yaml is only a hint here: a field of the wrong type is ignored, never trusted.
    names = info.get("relative_file_paths")
    listed = [src / name for name in names if isinstance(name, str) and name and "/" not in name] \
        if isinstance(names, list) else []
    files = [f for f in listed if f.is_file()] or sorted(src.glob("*.mcap"), key=_split_index)
    if not files:
        raise BagError(f"{src} holds no .mcap file to recover")
    return files, info


def _split_index(path: Path) -> tuple[str, int]:
    stem, _, number = path.stem.rpartition("_")
    return (stem, int(number)) if number.isdigit() else (path.stem, -1)


def _bag_folder_of(src: Path) -> Path | None:
    """Return the bag folder holding the ``.mcap`` file ``src`` (one with metadata.yaml or named like it), else None."""
    if not src.is_file():
        return None
    folder = src.parent.resolve()
    stem, _ = _split_index(src)
    if (folder / "metadata.yaml").is_file() or stem == folder.name:
        return folder
    return None


def _default_dst(src: Path) -> Path:
    if not src.is_file():
        return src.parent / f"{src.name}_recovered"
    folder = _bag_folder_of(src)
    return (folder.parent if folder is not None else src.parent) / f"{src.stem}_recovered"


def _check_magic(files: list[Path]) -> None:
    for source in files:
        try:
            with source.open("rb") as f:
                head = f.read(len(_MAGIC))
        except OSError as err:
            raise BagError(f"cannot read {source}: {err.strerror or err}") from err
        if head != _MAGIC:
            raise BagError(f"{source} is not an MCAP file (it does not start with the MCAP magic)")


class _Copier:
    """Copy the complete records of one MCAP stream into a new, finished MCAP file."""

    def __init__(
        self, out: BinaryIO, topics: dict[str, TopicRecord], custom: dict[str, str], *, take_custom: bool
    ) -> None:
        self.writer = Writer(out, chunk_size=256 * 1024, compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library=writer_library())
        self.topics = topics
        self.custom = custom
        self.take_custom = take_custom
        self.schemas: dict[int, int] = {}
        self.schema_names: dict[int, str] = {}
        self.channels: dict[int, tuple[int, TopicRecord]] = {}
        self.file = FileRecord("")

    def schema(self, record: Schema) -> None:
        if record.id in self.schemas:
            return
        self.schemas[record.id] = self.writer.register_schema(record.name, record.encoding, record.data)
        self.schema_names[record.id] = record.name

    def channel(self, record: Channel) -> None:
        if record.id in self.channels:
            return
        new_schema = self.schemas.get(record.schema_id, 0)
        new_id = self.writer.register_channel(
            record.topic, record.message_encoding, new_schema, dict(record.metadata)
        )
        topic = self.topics.get(record.topic)
        if topic is None:
            topic = TopicRecord(
                record.topic,
                self.schema_names.get(record.schema_id, ""),
                record.metadata.get("offered_qos_profiles", ""),
                record.metadata.get("topic_type_hash", ""),
            )
            self.topics[record.topic] = topic
        self.channels[record.id] = (new_id, topic)

    def message(self, record: Message) -> bool:
        entry = self.channels.get(record.channel_id)
        if entry is None:
            return False
        new_id, topic = entry
        self.writer.add_message(new_id, record.log_time, record.data, record.publish_time, record.sequence)
        topic.count += 1
        f = self.file
        f.count += 1
        f.start_ns = record.log_time if f.start_ns is None else min(f.start_ns, record.log_time)
        f.end_ns = record.log_time if f.end_ns is None else max(f.end_ns, record.log_time)
        return True

    def other(self, record: object) -> None:
        if isinstance(record, Metadata) and record.name != "rosbag2":
            self.writer.add_metadata(record.name, dict(record.metadata))
            if record.name == MCAP_METADATA_NAME and self.take_custom:
                self.custom.update(record.metadata)
        elif isinstance(record, Attachment):
            self.writer.add_attachment(
                record.create_time, record.log_time, record.name, record.media_type, record.data
            )


def _copy_file(
    source: Path,
    output: Path,
    topics: dict[str, TopicRecord],
    custom: dict[str, str],
    *,
    take_custom: bool,
    progress: Callable[[int], None] | None,
) -> tuple[FileRecovery, FileRecord]:
    result = FileRecovery(source=source, output=output, source_bytes=source.stat().st_size)
    with source.open("rb") as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise BagError(f"{source} is not an MCAP file (it does not start with the MCAP magic)")
        f.seek(0)
        with output.open("xb") as out:
            copier = _Copier(out, topics, custom, take_custom=take_custom)
            copier.file = FileRecord(output.name)
            records = StreamReader(f, emit_chunks=True, validate_crcs=True).records
            result.stopped_at = len(_MAGIC)
            while True:
                try:
                    record = next(records)
                    inner = (
                        breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                    )
                except StopIteration:
                    result.complete = True
                    break
                except Exception as err:  # any exception here is the cut: EndOfFile, CRC, zstd, struct
                    result.stop_reason = f"{type(err).__name__}: {err}".rstrip(": ")
                    break
                if isinstance(record, (DataEnd, Footer)):
                    # The data section is over; the summary after it only repeats what was read.
                    result.complete = True
                    result.stopped_at = result.source_bytes
                    break
                for item in inner:
                    if isinstance(item, Schema):
                        copier.schema(item)
                    elif isinstance(item, Channel):
                        copier.channel(item)
                    elif isinstance(item, Message):
                        result.messages += copier.message(item)
                    else:
                        copier.other(item)
                result.chunks += isinstance(record, Chunk)
                result.stopped_at = f.tell()
                if progress is not None:
                    progress(result.stopped_at)
            info = bagfile_information(list(topics.values()), [copier.file], custom)
            copier.writer.add_metadata("rosbag2", {"serialized_metadata": metadata_text(info, inner=True)})
            copier.writer.finish()
            out.flush()
            os.fsync(out.fileno())
    return result, copier.file


def recover_bag(
    src: str | os.PathLike[str],
    dst: str | os.PathLike[str] | None = None,
    *,
    progress: Progress | None = None,
) -> RecoverResult:
    """
    Rebuild a valid bag from ``src`` (a bag folder, with or without ``metadata.yaml``, or a bare ``.mcap``).

    Every complete record of each source MCAP file is kept; reading a file stops at its
    first incomplete or corrupt record (the open chunk at the moment of the kill). The
    recovered bag is written to the new folder ``dst`` (default ``<src>_recovered`` beside
    ``src``): MCAP files with summary, indexes and footer, and ``metadata.yaml`` (rosbag2
    version 9) with the recovered counts. ``custom_data`` comes from the source's
    ``metadata.yaml`` if there is one, else from the MCAP metadata record ``bistable_sim``.
    ``src`` is never modified. Raises ``BagError`` for a missing or non-MCAP source and an
    existing non-empty ``dst``. ``progress(done, total)`` reports source bytes read.
    """
    src = Path(src)
    files, info = _source_files(src)
    _check_magic(files)
    if dst is not None and not str(dst).strip():
        raise BagError("the destination must not be empty")
    dst = Path(dst) if dst is not None else _default_dst(src)
    inside = [src.resolve()] + ([folder] if (folder := _bag_folder_of(src)) is not None else [])
    for outer in inside:
        if dst.resolve() == outer or outer in dst.resolve().parents:
            raise BagError(f"destination {dst} must lie outside the source {outer}")
    with atomic_dir(dst) as tmp:
        return _recover_into(src, dst, tmp, files, info, progress)


def _recover_into(src: Path, dst: Path, tmp: Path, files: list[Path], info: dict[str, Any],
                  progress: Progress | None) -> RecoverResult:
    given = info.get("custom_data")
    custom: dict[str, str] = {str(k): str(v) for k, v in given.items()} if isinstance(given, dict) else {}
    from_yaml = bool(custom)
    topics: dict[str, TopicRecord] = {}
    result = RecoverResult(src=src, dst=dst)
    file_records = []
    total = sum(f.stat().st_size for f in files)
    done = 0

    def report(position: int) -> None:
        if progress is not None:
            progress(done + position, total)

    try:
        for i, source in enumerate(files):
            name = f"{dst.name}_{i}.mcap"
            recovery, file_record = _copy_file(
                source, tmp / name, topics, custom, take_custom=not from_yaml, progress=report
            )
            recovery.output = dst / name
            done += recovery.source_bytes
            result.files.append(recovery)
            file_records.append(file_record)
        write_metadata_yaml(tmp, bagfile_information(list(topics.values()), file_records, custom))
    except OSError as err:
        raise BagError(f"writing the recovered bag {dst} failed: {err.strerror or err}") from err
    result.messages = sum(f.messages for f in result.files)
    result.topics = {t.name: t.count for t in topics.values()}
    return result
