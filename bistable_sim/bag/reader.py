"""
Read bistable_sim bags: rosbag2 folders (``metadata.yaml`` + MCAP files) or bare ``.mcap`` files.

Topics are found by message type, not by name. ``read_states`` has a fast path that reads
the MCAP chunks itself, finds the state messages through the chunks' message indexes, and
decodes the SliderState records of about 1 MiB of chunks at a time as one matrix of records
(``cdr.decode_into``) straight into one output array sized from the summary's message
counts; the slow path deserialises every message with rosbags. Both give the same array.
"""

from __future__ import annotations

import io
import json
import os
import sqlite3
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import ChunkIndex
from mcap.summary import Summary
from mcap.writer import MCAP0_MAGIC
from numpy.lib.stride_tricks import as_strided

from bistable_sim.bag import cdr
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.schemas import (
    MESSAGE_ENCODING,
    RUN_PARAMETERS,
    SLIDER_STATE,
    STICK_SLIP_EVENT,
    shared_typestore,
    typestore,
)
from bistable_sim.units import NS_PER_S

Progress = Callable[[int, int], None]
"""Called as ``progress(done, total)`` in messages of the topics being read, once per chunk."""

STATES_DTYPE = np.dtype([("log_time_ns", np.int64), *cdr.STATE_FIELDS], align=True)
"""``read_states`` rows: the bag's log time (receive time) [ns], then ``cdr.STATE_DTYPE``."""

EVENTS_DTYPE = np.dtype(
    [
        ("log_time_ns", np.int64),
        ("stamp_ns", np.int64),
        ("segment", np.uint32),
        ("kind", np.uint8),
        ("tau", np.float64),
        ("z", np.float64),
        ("z_dot", np.float64),
        ("contact_force", np.float64),
        ("phase_before", np.uint8),
        ("phase_after", np.uint8),
        ("belt_speed", np.float64),
        ("normal_load", np.float64),
        ("value", np.float64),
    ],
    align=True,
)
"""
``read_events`` rows: log time and header stamp [ns], then the StickSlipEvent fields.

``kind`` is a ``core.hybrid.EventKind`` value, ``phase_*`` ``core.model.Phase`` values; the
``command`` strings come as a separate list, one per row.
"""

PARAMS_KEY = "bistable_sim.params"
VERSION_KEY = "bistable_sim.version"
MCAP_METADATA_NAME = "bistable_sim"
_MESSAGE_OPCODE = int(Opcode.MESSAGE)  # a plain int: compared per record in the scan loops
_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8
_RECOVER_HINT = "run `recover_bag {}` to rebuild a readable bag from its complete chunks"


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: name, message type and message count."""

    name: str
    msgtype: str
    message_count: int


@dataclass(frozen=True)
class Bag:
    """
    An opened (validated) bag: its files, topics and metadata.

    ``path`` is what was given (folder or ``.mcap``); ``files`` the MCAP files in order;
    ``info`` the ``rosbag2_bagfile_information`` mapping of ``metadata.yaml`` (empty for a
    bare ``.mcap``); ``custom_data`` from ``metadata.yaml``, else from the MCAP metadata
    record ``bistable_sim``. Times are log times in integer nanoseconds. ``summaries`` are
    the files' MCAP summaries (schemas, channels, statistics, chunk indexes; empty for other
    storages). ``storage`` is ``mcap``, ``sqlite3`` (rosbag2) or ``ros1``; ``warnings`` the
    ways ``metadata.yaml`` was unusable or disagreed with the messages, one line each.
    """

    path: Path
    files: tuple[Path, ...]
    topics: dict[str, TopicInfo]
    message_count: int
    start_ns: int
    end_ns: int
    custom_data: dict[str, str]
    info: dict[str, Any] = field(default_factory=dict)
    summaries: tuple[Summary, ...] = field(default=(), repr=False, compare=False)
    storage: str = "mcap"
    warnings: tuple[str, ...] = ()

    def topics_of_type(self, msgtype: str) -> list[str]:
        """Return the names of the topics carrying ``msgtype``, sorted."""
        return sorted(t.name for t in self.topics.values() if t.msgtype == msgtype)

    def require_type(self, msgtype: str) -> list[str]:
        """Return the topics of ``msgtype``; raise ``BagError`` listing the bag's topics if none."""
        names = self.topics_of_type(msgtype)
        if not names:
            have = ", ".join(f"{t.name} ({t.msgtype})" for t in self.topics.values()) or "none"
            raise BagError(f"{self.path} has no topic of type {msgtype}; its topics: {have}")
        return names


def _summary(path: Path, bag: Path | None = None) -> tuple[Summary, dict[str, dict[str, str]]]:
    """
    Read an MCAP file's summary and metadata records; BagError if it is not complete.

    ``bag`` is the folder the file belongs to (the path ``recover_bag`` is told to take:
    recovering the file alone would put the rebuilt bag inside the damaged one).
    """
    hint = _RECOVER_HINT.format(path if bag is None else bag)
    try:
        with path.open("rb") as f:
            head = f.read(len(MCAP0_MAGIC))
            if head != MCAP0_MAGIC:
                raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
            f.seek(-len(MCAP0_MAGIC), io.SEEK_END)
            if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
                raise BagError(
                    f"{path} is truncated (no MCAP footer: the recording was cut off); " + hint
                )
            f.seek(0)
            reader = SeekingReader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise BagError(f"{path} has no MCAP summary; " + hint)
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    except BagError:
        raise
    except (McapError, OSError, ValueError, OverflowError, struct.error) as err:
        raise BagError(f"{path} is not a readable MCAP file ({err}); " + hint) from err
    return summary, metadata


def _problem(meta_path: Path, name: str, want: str, value: Any, effect: str) -> str:
    return f"{meta_path}: {name} must be {want}, got {value!r}; {effect}"


def _load_metadata_yaml(folder: Path) -> tuple[dict[str, Any], list[str]]:
    """
    Read ``folder/metadata.yaml`` as a hint: return its ``rosbag2_bagfile_information`` and warnings.

    The messages are the truth, so a field of the wrong type is not fatal: it is reported
    (one line each) and ignored; an unreadable file gives an empty mapping and a warning.
    """
    meta_path = folder / "metadata.yaml"
    warnings: list[str] = []
    try:
        loaded = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        reason = " ".join(str(err).split())
        return {}, [f"{meta_path} cannot be read ({reason}); using the data files in {folder}"]
    info = loaded.get("rosbag2_bagfile_information") if isinstance(loaded, dict) else None
    if not isinstance(info, dict):
        return {}, [f"{meta_path} has no rosbag2_bagfile_information mapping; using the data files in {folder}"]
    info = dict(info)
    checks: list[tuple[str, str, Callable[[Any], bool]]] = [
        ("version", "an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
        ("storage_identifier", "a string (mcap or sqlite3)", lambda v: isinstance(v, str)),
        ("relative_file_paths", "a list of file names",
         lambda v: isinstance(v, list) and all(isinstance(x, str) for x in v)),
        ("files", "a list of {path: ...} mappings",
         lambda v: isinstance(v, list) and all(isinstance(x, dict) and isinstance(x.get("path"), str) for x in v)),
        ("starting_time", "a mapping {nanoseconds_since_epoch: integer}",
         lambda v: isinstance(v, dict) and isinstance(v.get("nanoseconds_since_epoch"), int)),
        ("duration", "a mapping {nanoseconds: integer}",
         lambda v: isinstance(v, dict) and isinstance(v.get("nanoseconds"), int)),
        ("message_count", "an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
        ("topics_with_message_count", "a list of {topic_metadata: {name, type}, message_count} mappings",
         _topic_entries_ok),
        ("custom_data", "a mapping of strings to strings (or null)",
         lambda v: v is None or (isinstance(v, dict) and all(isinstance(k, str) and isinstance(x, str)
                                                              for k, x in v.items()))),
        ("ros_distro", "a string", lambda v: isinstance(v, str)),
    ]
    for name, want, ok in checks:
        if name in info and not ok(info[name]):
            warnings.append(_problem(meta_path, name, want, info.pop(name), "ignored"))
    return info, warnings


def _topic_entries_ok(value: Any) -> bool:
    if not isinstance(value, list):
        return False
    for entry in value:
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not (isinstance(meta, dict) and isinstance(meta.get("name"), str) and isinstance(meta.get("type"), str)
                and isinstance(entry.get("message_count"), int)):
            return False
    return True


_SQLITE_MAGIC = b"SQLite format 3\x00"
_ROS1_MAGIC = b"#ROSBAG V2.0"
_STORAGE_SUFFIXES = {".mcap": "mcap", ".db3": "sqlite3", ".bag": "ros1"}


def _sniff(path: Path) -> str:
    """Return the storage of one file from its first bytes: mcap, sqlite3, ros1 or ""."""
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError as err:
        raise BagError(f"{path} cannot be read: {err}") from err
    if head.startswith(MCAP0_MAGIC):
        return "mcap"
    if head.startswith(_SQLITE_MAGIC):
        return "sqlite3"
    if head.startswith(_ROS1_MAGIC):
        return "ros1"
    return ""


def _folder_files(path: Path) -> tuple[str, tuple[Path, ...]]:
    """Return the storage and data files of a folder, found by their names (no usable metadata.yaml)."""
    for suffix in (".mcap", ".db3"):
        found = tuple(sorted(path.glob(f"*{suffix}")))
        if found:
            return _STORAGE_SUFFIXES[suffix], found
    return "", ()


def _bag_files(path: Path) -> tuple[str, tuple[Path, ...], dict[str, Any], list[str]]:
    """Return (storage, data files, metadata.yaml information, warnings) of a bag path."""
    if not path.is_dir():
        storage = _sniff(path) or _STORAGE_SUFFIXES.get(path.suffix, "")
        if not storage:
            raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic), "
                           "nor a rosbag2 sqlite3 file or a ROS 1 bag")
        return storage, (path,), {}, []
    globbed_storage, globbed = _folder_files(path)
    if not (path / "metadata.yaml").is_file():
        if globbed_storage == "mcap":
            raise BagError(
                f"{path} has MCAP files but no metadata.yaml (the recording did not close); "
                + _RECOVER_HINT.format(path)
            )
        if not globbed:
            raise BagError(f"{path} is not a bag: no metadata.yaml and no .mcap file in it")
        return globbed_storage, globbed, {}, [f"{path} has no metadata.yaml; reading {len(globbed)} .db3 files"]
    info, warnings = _load_metadata_yaml(path)
    names = info.get("relative_file_paths") or [f["path"] for f in info.get("files") or []]
    if names:
        files = tuple(path / name for name in names)
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{path} lacks the files its metadata.yaml lists: {', '.join(missing)}")
    elif globbed:
        files = globbed
        if info:
            warnings.append(f"{path / 'metadata.yaml'} lists no files; using {', '.join(f.name for f in files)}")
    else:
        raise BagError(f"{path / 'metadata.yaml'} lists no files and {path} holds no .mcap or .db3 file")
    sniffed = {_sniff(f) for f in files}
    if len(sniffed) != 1 or "" in sniffed or "ros1" in sniffed:
        kinds = ", ".join(f"{f.name}: {_sniff(f) or 'unknown'}" for f in files)
        raise BagError(f"{path}: its files must all be MCAP or all rosbag2 sqlite3, found {kinds}")
    storage = sniffed.pop()
    declared = info.get("storage_identifier")
    if declared is not None and declared != storage:
        warnings.append(f"{path / 'metadata.yaml'}: storage_identifier says {declared!r}, the files are {storage}")
    return storage, files, info, warnings


def _mcap_contents(files: tuple[Path, ...], bag: Path | None) -> dict[str, Any]:
    topics: dict[str, list] = {}
    total = 0
    start, end = None, None
    mcap_meta: dict[str, str] = {}
    summaries = []
    for file in files:
        summary, metadata = _summary(file, bag)
        summaries.append(summary)
        stats = summary.statistics
        counts = stats.channel_message_counts
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            msgtype = schema.name if schema is not None else ""
            entry = topics.setdefault(channel.topic, [msgtype, 0])
            entry[1] += counts.get(cid, 0)
        total += stats.message_count
        if stats.message_count:
            start = stats.message_start_time if start is None else min(start, stats.message_start_time)
            end = stats.message_end_time if end is None else max(end, stats.message_end_time)
        mcap_meta.update(metadata.get(MCAP_METADATA_NAME, {}))
    return {"topics": topics, "total": total, "start": start, "end": end, "custom": mcap_meta,
            "summaries": tuple(summaries)}


def _sqlite_connect(file: Path) -> sqlite3.Connection:
    try:
        return sqlite3.connect(f"file:{file}?mode=ro", uri=True)
    except sqlite3.Error as err:
        raise BagError(f"{file} is not a readable rosbag2 sqlite3 file ({err})") from err


def _sqlite_contents(files: tuple[Path, ...]) -> dict[str, Any]:
    topics: dict[str, list] = {}
    total = 0
    start, end = None, None
    for file in files:
        con = _sqlite_connect(file)
        try:
            names = {tid: (name, msgtype, fmt) for tid, name, msgtype, fmt in con.execute(
                "SELECT id, name, type, serialization_format FROM topics")}
            rows = con.execute(
                "SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id").fetchall()
        except sqlite3.Error as err:
            raise BagError(f"{file} is not a readable rosbag2 sqlite3 file ({err})") from err
        finally:
            con.close()
        for name, msgtype, fmt in names.values():
            if fmt != MESSAGE_ENCODING:
                raise BagError(f"{file}: topic {name} is serialised as {fmt!r}, only cdr is read")
            topics.setdefault(name, [msgtype, 0])
        for tid, count, first, last in rows:
            if tid in names:
                topics[names[tid][0]][1] += count
                total += count
                start = first if start is None else min(start, first)
                end = last if end is None else max(end, last)
    return {"topics": topics, "total": total, "start": start, "end": end, "custom": {}, "summaries": ()}


def _ros1_contents(files: tuple[Path, ...]) -> dict[str, Any]:
    from rosbags.rosbag1 import Reader as Ros1Reader
    from rosbags.rosbag1 import ReaderError as Ros1Error

    topics: dict[str, list] = {}
    total = 0
    start, end = None, None
    for file in files:
        try:
            with Ros1Reader(file) as bag1:
                for conn in bag1.connections:
                    entry = topics.setdefault(conn.topic, [conn.msgtype, 0])
                    entry[1] += conn.msgcount
                total += bag1.message_count
                if bag1.message_count:
                    start = bag1.start_time if start is None else min(start, bag1.start_time)
                    end = bag1.end_time - 1 if end is None else max(end, bag1.end_time - 1)
        except Ros1Error as err:
            raise BagError(f"{file} is not a readable ROS 1 bag ({err})") from err
    return {"topics": topics, "total": total, "start": start, "end": end, "custom": {}, "summaries": ()}


def _metadata_disagreements(path: Path, info: dict[str, Any], topics: dict[str, list]) -> list[str]:
    """Where ``metadata.yaml``'s topic list and counts disagree with the data files, one line each."""
    listed = info.get("topics_with_message_count")
    if listed is None:
        return []
    meta = {e["topic_metadata"]["name"]: (e["topic_metadata"]["type"], e["message_count"]) for e in listed}
    found = {name: (t, n) for name, (t, n) in topics.items()}
    diffs = []
    for name in sorted(set(meta) | set(found)):
        if name not in meta:
            diffs.append(f"{name} ({found[name][1]} messages) is not listed")
        elif name not in found:
            diffs.append(f"{name} is listed but not in the files")
        elif meta[name] != found[name]:
            diffs.append(f"{name}: listed {meta[name][0]} x {meta[name][1]}, the files hold {found[name][0]} x "
                         f"{found[name][1]}")
    if not diffs:
        return []
    shown = "; ".join(diffs[:4]) + (f"; and {len(diffs) - 4} more" if len(diffs) > 4 else "")
    return [f"{path / 'metadata.yaml'} disagrees with the messages (they are used): {shown}"]


def is_bag(path: str | os.PathLike[str]) -> bool:
    """
    Tell whether ``path`` looks like a bag (by name, not content).

    A bag is a folder with ``metadata.yaml`` or with data files named as rosbag2 names them
    (``<folder>_0.mcap``: a recording that did not close), or a ``.mcap``, ``.db3`` or ``.bag``
    file. A folder of other ``.mcap`` files or of bag folders is a folder of bags.
    """
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or any(
            f.name.startswith(f"{path.name}_") for f in _folder_files(path)[1])
    return path.is_file() and path.suffix in _STORAGE_SUFFIXES


def open_bag(path: str | os.PathLike[str]) -> Bag:
    """
    Open and validate a bag: a rosbag2 folder, a bare ``.mcap`` or ``.db3`` file, or a ROS 1 ``.bag``.

    A rosbag2 folder holds MCAP or sqlite3 files, one or several (a split or merged bag).

    Topics, counts and times come from the data files (``metadata.yaml`` is a hint: its
    disagreements and wrongly typed fields are in ``Bag.warnings``). Raises ``BagError`` for
    a missing path, a folder without data files, a file of no known storage, and a truncated
    MCAP file (no footer: suggests ``recover_bag``).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    storage, files, info, warnings = _bag_files(path)
    if storage == "mcap":
        found = _mcap_contents(files, path if path.is_dir() else None)
    elif storage == "sqlite3":
        found = _sqlite_contents(files)
    else:
        found = _ros1_contents(files)
    warnings += _metadata_disagreements(path, info, found["topics"])
    custom = info.get("custom_data") or found["custom"]
    return Bag(
        path=path,
        files=files,
        topics={name: TopicInfo(name, t, n) for name, (t, n) in found["topics"].items()},
        message_count=found["total"],
        start_ns=found["start"] or 0,
        end_ns=found["end"] or 0,
        custom_data={str(k): str(v) for k, v in custom.items()},
        info=info,
        summaries=found["summaries"],
        storage=storage,
        warnings=tuple(warnings),
    )


_MAX_CHUNK_BYTES = 1 << 30
"""The largest uncompressed chunk believed (rosbag2 and our recorder write KiB to a few MiB)."""


def _decompress_into(compression: str, data: memoryview, dest: memoryview, zstd: Any) -> int:
    """Decompress one chunk's records into ``dest``; return the number of bytes written."""
    if compression == "zstd":
        stream = zstd.stream_reader(data, read_across_frames=True)
        done = 0
        while done < len(dest):
            got = stream.readinto(dest[done:])
            if not got:
                break
            done += got
        return done
    if compression == "lz4":
        import lz4.frame  # only needed for lz4 bags

        data = memoryview(lz4.frame.decompress(data))
    elif compression != "":
        raise BagError(f"unsupported chunk compression {compression!r}")
    size = min(len(data), len(dest))
    dest[:size] = data[:size]
    return size


def _read_chunk(
    f: io.BufferedReader, index: ChunkIndex, zstd: Any, space: Callable[[int], memoryview]
) -> tuple[memoryview, memoryview]:
    """
    Read a chunk record and the message indexes after it in one read; return (records, raw bytes).

    The records are decompressed into ``space(uncompressed size)``, the view returned first.
    """
    end = index.chunk_start_offset + index.chunk_length + index.message_index_length
    if end > os.fstat(f.fileno()).st_size or index.uncompressed_size > _MAX_CHUNK_BYTES:
        # A damaged chunk index must not make us allocate what the file cannot hold.
        raise BagError(f"the chunk index at offset {index.chunk_start_offset} is implausible (length "
                       f"{index.chunk_length}, {index.uncompressed_size} bytes uncompressed): the file is damaged")
    f.seek(index.chunk_start_offset)
    blob = memoryview(f.read(index.chunk_length + index.message_index_length))
    if len(blob) < index.chunk_length or blob[0] != Opcode.CHUNK:
        raise BagError(f"no chunk record at offset {index.chunk_start_offset}: the file is damaged")
    # Chunk body: start, end, uncompressed size (u64), crc (u32), compression (string), records (u64 + bytes).
    _, _, size, crc, name_len = struct.unpack_from("<QQQII", blob, 9)
    pos = 9 + 32
    compression = bytes(blob[pos : pos + name_len]).decode()
    pos += name_len
    (data_len,) = struct.unpack_from("<Q", blob, pos)
    if size > _MAX_CHUNK_BYTES:
        raise BagError(f"the chunk at offset {index.chunk_start_offset} claims {size} bytes uncompressed: "
                       "the file is damaged")
    dest = space(size)
    try:
        written = _decompress_into(compression, blob[pos + 8 : pos + 8 + data_len], dest, zstd)
    except (zstandard.ZstdError, RuntimeError) as err:  # lz4.frame raises RuntimeError
        raise BagError(
            f"the chunk at offset {index.chunk_start_offset} cannot be decompressed ({err}): the file is damaged"
        ) from err
    if written != size:
        raise BagError(
            f"the chunk at offset {index.chunk_start_offset} holds {written} bytes of records,"
            f" its header says {size}: the file is damaged"
        )
    if crc and zlib.crc32(dest[:size]) != crc:
        # Decompressed garbage must never pass for data (a flipped byte gave z = 1.9e54).
        raise BagError(f"the chunk at offset {index.chunk_start_offset} fails its CRC check: the file is damaged")
    return dest, blob


def _read_at(f: io.BufferedReader, offset: int, size: int) -> bytes:
    """Return up to ``size`` bytes at ``offset`` (fewer past the end; none where the file system cannot seek)."""
    try:
        f.seek(offset)
        return f.read(size)
    except (OSError, OverflowError, ValueError):  # a damaged offset, e.g. beyond the largest file possible
        return b""


def _index_offsets(
    f: io.BufferedReader, index: ChunkIndex, blob: memoryview, channel_ids: set[int]
) -> np.ndarray | None:
    """Message offsets in the chunk (uncompressed) of ``channel_ids``, from the message indexes."""
    if not index.message_index_offsets:
        return None
    parts = []
    for cid, offset in index.message_index_offsets.items():
        if cid not in channel_ids:
            continue
        rel = offset - index.chunk_start_offset
        if 0 <= rel and rel + 15 <= len(blob):
            record = blob[rel:]
        else:
            record = memoryview(_read_at(f, offset, 15))
        if len(record) < 15:
            raise BagError(f"the message index at offset {offset} lies outside the file: the file is damaged")
        opcode, _length, _cid, size = struct.unpack_from("<BQHI", record, 0)
        if opcode != Opcode.MESSAGE_INDEX:
            raise BagError(f"expected a message index record at offset {offset}, found opcode {opcode:#x}")
        if len(record) < 15 + size:
            pairs = np.frombuffer(_read_at(f, offset + 15, size - size % 8), dtype="<u8")
        else:
            pairs = np.frombuffer(record, dtype="<u8", count=size // 8, offset=15)
        parts.append(pairs[1::2].astype(np.int64))
    if not parts:
        return np.empty(0, dtype=np.int64)
    return np.sort(np.concatenate(parts)) if len(parts) > 1 else parts[0]


def _scan_offsets(data: bytes | memoryview, channel_ids: set[int]) -> np.ndarray:
    """Message offsets of ``channel_ids`` found by walking the chunk's records."""
    found = []
    pos, size = 0, len(data)
    while pos + 9 <= size:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if opcode == _MESSAGE_OPCODE and struct.unpack_from("<H", data, pos + 9)[0] in channel_ids:
            found.append(pos)
        pos += 9 + length
    return np.asarray(found, dtype=np.int64)


def _iter_chunks(
    file: Path, summary: Summary, channel_ids: set[int], space: Callable[[int], memoryview]
) -> Iterator[tuple[memoryview, ChunkIndex, np.ndarray | None]]:
    """Yield the chunks holding ``channel_ids``: records (decompressed into ``space``), index, offsets."""
    zstd = zstandard.ZstdDecompressor()
    with file.open("rb") as f:
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if index.message_index_offsets and not channel_ids & set(index.message_index_offsets):
                continue
            data, blob = _read_chunk(f, index, zstd, space)
            offsets = _index_offsets(f, index, blob, channel_ids)
            yield data, index, offsets


def _sorted(rows: np.ndarray) -> np.ndarray:
    times = rows["log_time_ns"]
    if times.size < 2 or np.all(times[1:] >= times[:-1]):
        return rows
    return rows[np.argsort(times, kind="stable")]


def _record_rows(buf: np.ndarray, offsets: np.ndarray, width: int) -> np.ndarray:
    """
    Return the ``width`` bytes at each of ``offsets`` of ``buf`` as an (n, width) uint8 array.

    Evenly spaced records (a chunk of one topic) are a strided view; others are gathered, one
    memcpy per record. The caller checks that ``offsets + width`` stays within ``buf``.
    """
    n = offsets.size
    if n > 1:
        step = int(offsets[1] - offsets[0])
        if step >= width and np.all(np.diff(offsets) == step):
            return as_strided(buf[int(offsets[0]) :], shape=(n, width), strides=(step, 1), writeable=False)
    every = np.ndarray(shape=(buf.size - width + 1,), dtype=f"V{width}", buffer=buf, strides=(1,))
    return every[offsets].view(np.uint8).reshape(n, width)


def _decode_rows(rows: np.ndarray, out: np.ndarray) -> None:
    """Decode ``rows`` (n, width), whole message records of one length, into ``out`` (n,)."""
    out["log_time_ns"] = rows[:, 15:23].view("<i8")[:, 0]
    done = cdr.decode_into(rows, out, start=_MESSAGE_HEADER)
    left = np.flatnonzero(~done)
    if left.size:
        decoded = cdr.decode_states([rows[i, _MESSAGE_HEADER:].tobytes() for i in left.tolist()])
        for name in cdr.STATE_DTYPE.names:
            out[name][left] = decoded[name]


def _decode_records(buf: np.ndarray, offsets: np.ndarray, out: np.ndarray) -> None:
    """
    Decode the SliderState message records at ``offsets`` of ``buf`` into ``out`` (same length).

    ``buf`` holds uncompressed MCAP records (uint8, 1-d). The records' opcodes and lengths are
    checked in numpy; the records of each length (one length in a bag written by one node)
    become one (n, width) matrix for ``cdr.decode_into``; only payloads it declines are
    deserialised one by one.
    """
    n = offsets.size
    if n == 0:
        return
    if offsets.min() < 0 or offsets.max() + _MESSAGE_HEADER > buf.size or np.any(buf[offsets] != _MESSAGE_OPCODE):
        raise BagError("a message index points outside the chunk or not at a message record")
    first = int(offsets[0])
    length = int.from_bytes(buf[first + 1 : first + 9].tobytes(), "little")
    if length >= _MESSAGE_HEADER - 9 and offsets.max() + 9 + length <= buf.size:
        rows = _record_rows(buf, offsets, 9 + length)
        if np.all(rows[:, 1:9].view("<u8")[:, 0] == length):
            _decode_rows(rows, out)
            return
    every = np.ndarray(shape=(buf.size - 8,), dtype="<u8", buffer=buf, strides=(1,))
    lengths = every[offsets + 1]
    if np.any(lengths < _MESSAGE_HEADER - 9):
        raise BagError("a message record is shorter than a message record's header")
    if np.any(lengths > (buf.size - 9 - offsets).astype(np.uint64)):
        raise BagError("a message record runs past the end of its chunk")
    for length in np.unique(lengths).tolist():
        which = np.flatnonzero(lengths == length)
        part = np.empty(which.size, dtype=out.dtype)
        _decode_rows(_record_rows(buf, offsets[which], 9 + length), part)
        out[which] = part


class _Pending:
    """
    Uncompressed chunks waiting to be decoded together: one reused buffer and the state offsets.

    Chunks are decompressed straight into the buffer (``space``), so a batch needs no copy.
    """

    LIMIT = 2**20
    """
    Bytes of chunk data gathered before they are decoded.

    Big enough to amortise numpy's per-call cost over thousands of records, small enough that
    the buffer and the record matrix stay in a core's L2 cache (on the one-hour bench bag,
    4 MiB batches read ~10% slower, 16 MiB ~35%).
    """

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.offsets: list[np.ndarray] = []
        self.size = 0

    def space(self, size: int) -> memoryview:
        """Return a writable view of the ``size`` bytes after the chunks added so far."""
        if self.size + size > len(self.buffer):
            # A new buffer, not a resize: numpy views of the last batch may still export the old one.
            bigger = bytearray(max(2 * len(self.buffer), self.size + size))
            bigger[: self.size] = memoryview(self.buffer)[: self.size]
            self.buffer = bigger
        return memoryview(self.buffer)[self.size : self.size + size]

    def add(self, size: int, offsets: np.ndarray) -> None:
        """Keep the ``size`` bytes last written into ``space`` if they hold state records."""
        if offsets.size:
            self.offsets.append(offsets + self.size)
            self.size += size

    def take(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the chunks as one uint8 array and the offsets into it, and empty the batch."""
        buf = np.frombuffer(self.buffer, dtype=np.uint8, count=self.size)
        offsets = self.offsets[0] if len(self.offsets) == 1 else np.concatenate(self.offsets)
        self.offsets, self.size = [], 0
        return buf, offsets


def _unchunked_offsets(file: Path, channel_ids: set[int]) -> tuple[np.ndarray, np.ndarray]:
    """Return the whole file as uint8 and the offsets of the ``channel_ids`` message records outside chunks."""
    data = np.fromfile(file, dtype=np.uint8)
    return data, _scan_offsets(memoryview(data)[len(MCAP0_MAGIC):], channel_ids) + len(MCAP0_MAGIC)


def _read_states_mcap(bag: Bag, topics: list[str], progress: Progress | None) -> np.ndarray:
    total = sum(bag.topics[t].message_count for t in topics)
    out = np.empty(total, dtype=STATES_DTYPE)
    filled = done = 0
    pending = _Pending()

    def grow(end: int) -> None:
        nonlocal out
        if end > out.size:  # the summary's message counts were short
            grown = np.empty(max(end, 2 * out.size), dtype=STATES_DTYPE)
            grown[:filled] = out[:filled]
            out = grown

    def decode_pending() -> None:
        nonlocal filled
        buf, offsets = pending.take()
        end = filled + offsets.size
        grow(end)
        _decode_records(buf, offsets, out[filled:end])
        filled = end

    for file, summary in zip(bag.files, bag.summaries, strict=True):
        channel_ids = {cid for cid, ch in summary.channels.items() if ch.topic in topics}
        if not summary.chunk_indexes:
            # An unchunked file (mcap's Writer with use_chunking=False): records in the data section.
            data, offsets = _unchunked_offsets(file, channel_ids)
            grow(filled + offsets.size)
            _decode_records(data, offsets, out[filled:filled + offsets.size])
            filled += offsets.size
            done += offsets.size
            if progress is not None:
                progress(done, total)
            continue
        for data, _index, offsets in _iter_chunks(file, summary, channel_ids, pending.space):
            if offsets is None:
                offsets = _scan_offsets(data, channel_ids)
            pending.add(len(data), offsets)
            if pending.size >= pending.LIMIT:
                decode_pending()
            done += offsets.size
            if progress is not None:
                progress(done, total)
        if pending.offsets:
            decode_pending()
    return _sorted(out[:filled] if filled < out.size else out)


def _sqlite_raw(bag: Bag, topics: list[str]) -> Iterator[tuple[str, int, bytes]]:
    """Yield ``(topic, log_time_ns, CDR bytes)`` of ``topics`` from every sqlite3 file, file by file in time order."""
    for file in bag.files:
        con = _sqlite_connect(file)
        try:
            ids = {tid: name for tid, name in con.execute("SELECT id, name FROM topics") if name in topics}
            if not ids:
                continue
            marks = ",".join("?" * len(ids))
            query = f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks}) ORDER BY timestamp, id"
            for tid, stamp, data in con.execute(query, tuple(ids)).fetchall():
                yield ids[tid], stamp, data
        except sqlite3.Error as err:
            raise BagError(f"{file} cannot be read as rosbag2 sqlite3 ({err})") from err
        finally:
            con.close()


def _read_states_sqlite(bag: Bag, topics: list[str], progress: Progress | None) -> np.ndarray:
    """
    Decode the SliderState blobs of sqlite3 files: the blobs of one length become one matrix for ``cdr.decode_into``.

    Only the payloads it declines (big-endian, unusual layouts) are deserialised one by one.
    """
    total = sum(bag.topics[t].message_count for t in topics)
    times: list[int] = []
    blobs: list[bytes] = []
    for _topic, stamp, data in _sqlite_raw(bag, topics):
        times.append(stamp)
        blobs.append(data)
    out = np.empty(len(blobs), dtype=STATES_DTYPE)
    out["log_time_ns"] = times
    lengths = np.fromiter(map(len, blobs), dtype=np.int64, count=len(blobs))
    for length in np.unique(lengths).tolist():
        which = np.flatnonzero(lengths == length)
        rows = np.frombuffer(b"".join(blobs[i] for i in which.tolist()), dtype=np.uint8).reshape(which.size, length)
        part = np.empty(which.size, dtype=STATES_DTYPE)
        done = cdr.decode_into(rows, part)
        left = np.flatnonzero(~done)
        if left.size:
            decoded = cdr.decode_states([rows[i].tobytes() for i in left.tolist()])
            for name in cdr.STATE_DTYPE.names:
                part[name][left] = decoded[name]
        for name in cdr.STATE_DTYPE.names:
            out[name][which] = part[name]
    if progress is not None:
        progress(len(blobs), total)
    return _sorted(out)


def _mcap_raw(bag: Bag, topics: list[str]) -> Iterator[tuple[str, int, bytes]]:
    """
    Yield ``(topic, log_time_ns, bytes)`` of ``topics`` from every MCAP file, file by file in log-time order.

    Chunked files: the records are found through the chunks' message indexes (or by walking a
    chunk without them), so a sparse topic costs a decompression per chunk, not a parse of
    every record; unchunked files are read by mcap's reader.
    """
    for file, summary in zip(bag.files, bag.summaries, strict=True):
        names = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in topics}
        if not summary.chunk_indexes:
            try:
                with file.open("rb") as f:
                    for _schema, channel, message in SeekingReader(f).iter_messages(topics=topics):
                        yield channel.topic, message.log_time, message.data
            except (McapError, OSError, ValueError, OverflowError, struct.error) as err:
                raise BagError(f"{file} cannot be read ({err})") from err
            continue
        found: list[tuple[int, str, bytes]] = []
        for data, _index, offsets in _iter_chunks(file, summary, set(names), lambda size: memoryview(bytearray(size))):
            if offsets is None:
                offsets = _scan_offsets(data, set(names))
            for offset in offsets.tolist():
                if offset + _MESSAGE_HEADER > len(data) or data[offset] != _MESSAGE_OPCODE:
                    raise BagError(f"{file}: a message index points outside its chunk or not at a message record")
                _op, length, cid, _seq, log_time = struct.unpack_from("<BQHIQ", data, offset)
                if offset + 9 + length > len(data) or cid not in names:
                    raise BagError(f"{file}: a message record runs past the end of its chunk")
                found.append((log_time, names[cid], bytes(data[offset + _MESSAGE_HEADER : offset + 9 + length])))
        found.sort(key=lambda item: item[0])
        for log_time, topic, payload in found:
            yield topic, log_time, payload


def _messages(bag: Bag, topics: list[str], progress: Progress | None) -> Iterator[tuple[str, int, Any]]:
    """
    Yield ``(topic, log_time_ns, message)`` of ``topics``, deserialised by rosbags.

    CDR containers (MCAP, sqlite3) are read here (mcap's reader, sqlite3) and each payload
    deserialised with our typestore, so nothing depends on ``metadata.yaml``; a ROS 1 bag is
    read by rosbags' AnyReader with the message definitions it carries.
    """
    total = sum(bag.topics[t].message_count for t in topics)
    step = max(1, total // 100)
    if bag.storage == "ros1":
        yield from _ros1_messages(bag, topics, progress, total, step)
        return
    store = shared_typestore()
    msgtypes = {t: bag.topics[t].msgtype for t in topics}
    raw = _mcap_raw(bag, topics) if bag.storage == "mcap" else _sqlite_raw(bag, topics)
    for done, (topic, log_time, data) in enumerate(raw, start=1):
        try:
            msg = store.deserialize_cdr(data, msgtypes[topic])
        except Exception as err:  # rosbags raises assorted errors on malformed payloads
            raise BagError(f"{bag.path}: a {msgtypes[topic]} message on {topic} at log time {log_time} ns "
                           f"cannot be deserialised ({err})") from err
        yield topic, log_time, msg
        if progress is not None and (done % step == 0 or done == total):
            progress(done, total)


def _ros1_messages(bag: Bag, topics: list[str], progress: Progress | None, total: int,
                   step: int) -> Iterator[tuple[str, int, Any]]:
    from rosbags.highlevel import AnyReader, AnyReaderError

    try:
        with AnyReader(list(bag.files), default_typestore=typestore()) as any_reader:
            conns = [c for c in any_reader.connections if c.topic in topics]
            for done, (conn, log_time, raw) in enumerate(any_reader.messages(connections=conns), start=1):
                yield conn.topic, log_time, any_reader.deserialize(raw, conn.msgtype)
                if progress is not None and (done % step == 0 or done == total):
                    progress(done, total)
    except AnyReaderError as err:
        raise BagError(f"rosbags cannot read {bag.path}: {err}") from err


def _stamp_ns(stamp: Any) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def _read_states_slow(bag: Bag, topics: list[str], progress: Progress | None) -> np.ndarray:
    rows = []
    for _topic, log_time, msg in _messages(bag, topics, progress):
        rows.append(
            (
                log_time,
                _stamp_ns(msg.header.stamp),
                msg.segment,
                *(getattr(msg, name) for name in cdr.FLOAT_FIELDS),
                msg.phase,
                msg.stick,
            )
        )
    return _sorted(np.array(rows, dtype=STATES_DTYPE))


def _topics(bag: Bag, msgtype: str, topics: list[str] | None) -> list[str]:
    if topics is None:
        return bag.require_type(msgtype)
    wrong = [t for t in topics if t not in bag.topics or bag.topics[t].msgtype != msgtype]
    if wrong:
        raise BagError(f"{bag.path} has no topic {', '.join(wrong)} of type {msgtype}")
    return list(topics)


def read_states(
    path: str | os.PathLike[str] | Bag, *, fast: bool = True, progress: Progress | None = None,
    topics: list[str] | None = None,
) -> np.ndarray:
    """
    Read every SliderState of a bag, in log-time order, as an array of ``STATES_DTYPE`` (n,).

    The states topic is found by type ``bistable_sim_msgs/msg/SliderState`` (all such topics
    are merged unless ``topics`` names them). ``fast=False`` deserialises each message with
    rosbags instead of decoding whole chunks (or sqlite3 blobs) with numpy; the result is
    identical. A ROS 1 bag (not CDR) is always read by rosbags.
    """
    bag = path if isinstance(path, Bag) else open_bag(path)
    topics = _topics(bag, SLIDER_STATE, topics)
    if fast and bag.storage == "mcap":
        return _read_states_mcap(bag, topics, progress)
    if fast and bag.storage == "sqlite3":
        return _read_states_sqlite(bag, topics, progress)
    return _read_states_slow(bag, topics, progress)


def read_events(
    path: str | os.PathLike[str] | Bag, *, progress: Progress | None = None, topics: list[str] | None = None,
) -> tuple[np.ndarray, list[str]]:
    """
    Read every StickSlipEvent of a bag, in log-time order.

    Returns ``(events, commands)``: an ``EVENTS_DTYPE`` array (n,) and the n ``command``
    strings. The topic is found by type ``bistable_sim_msgs/msg/StickSlipEvent`` (or named
    in ``topics``).
    """
    bag = path if isinstance(path, Bag) else open_bag(path)
    topics = _topics(bag, STICK_SLIP_EVENT, topics)
    rows, commands = [], []
    for _topic, log_time, msg in _messages(bag, topics, progress):
        rows.append(
            (
                log_time,
                _stamp_ns(msg.header.stamp),
                msg.segment,
                msg.kind,
                msg.tau,
                msg.z,
                msg.z_dot,
                msg.contact_force,
                msg.phase_before,
                msg.phase_after,
                msg.belt_speed,
                msg.normal_load,
                msg.value,
            )
        )
        commands.append(msg.command)
    events = np.array(rows, dtype=EVENTS_DTYPE)
    order = np.argsort(events["log_time_ns"], kind="stable")
    return events[order], [commands[i] for i in order]


def read_parameters(
    path: str | os.PathLike[str] | Bag, *, topics: list[str] | None = None
) -> list[tuple[int, dict[str, Any]]]:
    """
    Read the node's in-band run parameters (``bistable_sim_msgs/msg/RunParameters``), in log-time order.

    Returns ``(log_time_ns, values)`` per message; ``values`` maps every parameter name to its
    value: the message's typed fields (``stamp_ns``, ``version``, ``segment``, the model
    parameters, ``sample_rate``, ``z0``, ``z_dot0``) over the JSON of ``parameters_json``
    (the node's whole parameter set). An empty list when the bag has no such topic.
    """
    bag = path if isinstance(path, Bag) else open_bag(path)
    if topics is None:
        topics = bag.topics_of_type(RUN_PARAMETERS)
    if not topics:
        return []
    found = []
    for topic, log_time, msg in _messages(bag, _topics(bag, RUN_PARAMETERS, topics), None):
        try:
            values = json.loads(msg.parameters_json) if msg.parameters_json else {}
        except json.JSONDecodeError as err:
            raise BagError(f"{bag.path}: parameters_json of a message on {topic} is not valid JSON: {err}") from err
        if not isinstance(values, dict):
            raise BagError(f"{bag.path}: parameters_json of a message on {topic} must be a JSON object")
        values.update({name: getattr(msg, name) for name in RUN_PARAMETER_FIELDS})
        values["stamp_ns"] = _stamp_ns(msg.header.stamp)
        found.append((log_time, values))
    found.sort(key=lambda item: item[0])
    return found


RUN_PARAMETER_FIELDS = ("version", "segment", "zeta", "alpha", "normal_load", "belt_speed", "mu_s", "mu_k", "d",
                        "omega", "h", "sample_rate", "z0", "z_dot0")
"""The typed fields of ``RunParameters`` besides ``header`` and ``parameters_json``."""


def read_topic(
    path: str | os.PathLike[str], topic: str, *, progress: Progress | None = None
) -> list[tuple[int, Any]]:
    """Return ``(log_time_ns, message)`` for every message of ``topic``, deserialised by rosbags."""
    bag = open_bag(path)
    if topic not in bag.topics:
        raise BagError(
            f"{bag.path} has no topic {topic}; its topics: {', '.join(sorted(bag.topics)) or 'none'}"
        )
    return [(log_time, msg) for _, log_time, msg in _messages(bag, [topic], progress)]


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """
    Describe a bag: its run parameters, version and topics.

    Keys: ``custom_data`` (str to str, as stored), ``params`` (the JSON of
    ``bistable_sim.params`` parsed, or None), ``version`` (``bistable_sim.version`` or None),
    ``topics`` (name to ``{"type", "message_count"}``), ``message_count``, ``start_ns``,
    ``end_ns``, ``duration_ns``, ``files`` (paths), ``ros_distro`` (None for a bare ``.mcap``).
    """
    bag = open_bag(path)
    params = None
    if PARAMS_KEY in bag.custom_data:
        try:
            params = json.loads(bag.custom_data[PARAMS_KEY])
        except json.JSONDecodeError as err:
            raise BagError(f"{bag.path}: custom_data {PARAMS_KEY} is not valid JSON: {err}") from err
    return {
        "custom_data": dict(bag.custom_data),
        "params": params,
        "version": bag.custom_data.get(VERSION_KEY),
        "topics": {
            t.name: {"type": t.msgtype, "message_count": t.message_count} for t in bag.topics.values()
        },
        "message_count": bag.message_count,
        "start_ns": bag.start_ns,
        "end_ns": bag.end_ns,
        "duration_ns": bag.end_ns - bag.start_ns,
        "files": [str(f) for f in bag.files],
        "ros_distro": bag.info.get("ros_distro"),
    }
