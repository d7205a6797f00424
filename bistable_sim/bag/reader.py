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
import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import ChunkIndex
from mcap.summary import Summary
from numpy.lib.stride_tricks import as_strided

from bistable_sim.bag import cdr
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.schemas import SLIDER_STATE, STICK_SLIP_EVENT, typestore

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
_MAGIC = b"\x89MCAP0\r\n"
_MESSAGE_OPCODE = 0x05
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
    the files' MCAP summaries (schemas, channels, statistics, chunk indexes).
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
            head = f.read(len(_MAGIC))
            if head != _MAGIC:
                raise BagError(f"{path} is not an MCAP file (it does not start with the MCAP magic)")
            f.seek(-len(_MAGIC), io.SEEK_END)
            if f.read(len(_MAGIC)) != _MAGIC:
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
    except (McapError, OSError, ValueError, struct.error) as err:
        raise BagError(f"{path} is not a readable MCAP file ({err}); " + hint) from err
    return summary, metadata


def _load_metadata_yaml(folder: Path) -> dict[str, Any]:
    meta_path = folder / "metadata.yaml"
    try:
        loaded = yaml.safe_load(meta_path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise BagError(f"{meta_path} cannot be read: {err}") from err
    info = loaded.get("rosbag2_bagfile_information") if isinstance(loaded, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{meta_path} has no rosbag2_bagfile_information mapping")
    if info.get("storage_identifier") != "mcap":
        raise BagError(
            f"{meta_path}: storage_identifier must be mcap, got {info.get('storage_identifier')!r}"
        )
    return info


def open_bag(path: str | os.PathLike[str]) -> Bag:
    """
    Open and validate a bag folder (with ``metadata.yaml``) or a bare ``.mcap`` file.

    Raises ``BagError`` for a missing path, a folder without ``metadata.yaml`` or MCAP files,
    a file that is not MCAP, and a truncated file (no footer: suggests ``recover_bag``).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag {path} does not exist")
    info: dict[str, Any] = {}
    if path.is_dir():
        mcaps = sorted(path.glob("*.mcap"))
        if not (path / "metadata.yaml").is_file():
            if mcaps:
                raise BagError(
                    f"{path} has MCAP files but no metadata.yaml (the recording did not close); "
                    + _RECOVER_HINT.format(path)
                )
            raise BagError(f"{path} is not a bag: no metadata.yaml and no .mcap file in it")
        info = _load_metadata_yaml(path)
        names = info.get("relative_file_paths") or [f.get("path") for f in info.get("files") or []]
        if not names:
            raise BagError(f"{path / 'metadata.yaml'} lists no files")
        files = tuple(path / str(name) for name in names)
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f"{path} lacks the files its metadata.yaml lists: {', '.join(missing)}")
    else:
        files = (path,)

    topics: dict[str, list] = {}
    total = 0
    start, end = None, None
    mcap_meta: dict[str, str] = {}
    summaries = []
    for file in files:
        summary, metadata = _summary(file, path if path.is_dir() else None)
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
    custom = info.get("custom_data") or mcap_meta
    return Bag(
        path=path,
        files=files,
        topics={name: TopicInfo(name, t, n) for name, (t, n) in topics.items()},
        message_count=total,
        start_ns=start or 0,
        end_ns=end or 0,
        custom_data={str(k): str(v) for k, v in custom.items()},
        info=info,
        summaries=tuple(summaries),
    )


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
    f.seek(index.chunk_start_offset)
    blob = memoryview(f.read(index.chunk_length + index.message_index_length))
    if len(blob) < index.chunk_length or blob[0] != 0x06:
        raise BagError(f"no chunk record at offset {index.chunk_start_offset}: the file is damaged")
    # Chunk body: start, end, uncompressed size (u64), crc (u32), compression (string), records (u64 + bytes).
    _, _, size, _, name_len = struct.unpack_from("<QQQII", blob, 9)
    pos = 9 + 32
    compression = bytes(blob[pos : pos + name_len]).decode()
    pos += name_len
    (data_len,) = struct.unpack_from("<Q", blob, pos)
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
    return dest, blob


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
            f.seek(offset)
            record = memoryview(f.read(15))
        opcode, _length, _cid, size = struct.unpack_from("<BQHI", record, 0)
        if opcode != 0x07:
            raise BagError(f"expected a message index record at offset {offset}, found opcode {opcode:#x}")
        if len(record) < 15 + size:
            f.seek(offset + 15)
            pairs = np.frombuffer(f.read(size), dtype="<u8")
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


def _read_states_fast(bag: Bag, topics: list[str], progress: Progress | None) -> np.ndarray:
    total = sum(bag.topics[t].message_count for t in topics)
    out = np.empty(total, dtype=STATES_DTYPE)
    filled = done = 0
    pending = _Pending()

    def decode_pending() -> None:
        nonlocal out, filled
        buf, offsets = pending.take()
        end = filled + offsets.size
        if end > out.size:  # the summary's message counts were short
            grown = np.empty(max(end, 2 * out.size), dtype=STATES_DTYPE)
            grown[:filled] = out[:filled]
            out = grown
        _decode_records(buf, offsets, out[filled:end])
        filled = end

    for file, summary in zip(bag.files, bag.summaries, strict=True):
        channel_ids = {cid for cid, ch in summary.channels.items() if ch.topic in topics}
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


def _rosbags_messages(bag: Bag, topics: list[str], progress: Progress | None) -> Iterator[tuple[int, Any]]:
    from rosbags.highlevel import AnyReader, AnyReaderError

    total = sum(bag.topics[t].message_count for t in topics)
    step = max(1, total // 100)
    try:
        with AnyReader([bag.path], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in topics]
            for done, (conn, log_time, raw) in enumerate(reader.messages(connections=conns), start=1):
                yield log_time, reader.deserialize(raw, conn.msgtype)
                if progress is not None and (done % step == 0 or done == total):
                    progress(done, total)
    except AnyReaderError as err:
        raise BagError(f"rosbags cannot read {bag.path}: {err}") from err


def _stamp_ns(stamp: Any) -> int:
    """Return a ``builtin_interfaces/Time`` as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _read_states_slow(bag: Bag, topics: list[str], progress: Progress | None) -> np.ndarray:
    rows = []
    for log_time, msg in _rosbags_messages(bag, topics, progress):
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


def read_states(
    path: str | os.PathLike[str], *, fast: bool = True, progress: Progress | None = None
) -> np.ndarray:
    """
    Read every SliderState of a bag, in log-time order, as an array of ``STATES_DTYPE`` (n,).

    The states topic is found by type ``bistable_sim_msgs/msg/SliderState`` (all such topics
    are merged). ``fast=False`` deserialises each message with rosbags instead of decoding
    whole chunks with numpy; the result is identical.
    """
    bag = open_bag(path)
    topics = bag.require_type(SLIDER_STATE)
    if fast:
        return _read_states_fast(bag, topics, progress)
    return _read_states_slow(bag, topics, progress)


def read_events(
    path: str | os.PathLike[str], *, progress: Progress | None = None
) -> tuple[np.ndarray, list[str]]:
    """
    Read every StickSlipEvent of a bag, in log-time order.

    Returns ``(events, commands)``: an ``EVENTS_DTYPE`` array (n,) and the n ``command``
    strings. The topic is found by type ``bistable_sim_msgs/msg/StickSlipEvent``.
    """
    bag = open_bag(path)
    topics = bag.require_type(STICK_SLIP_EVENT)
    rows, commands = [], []
    for log_time, msg in _rosbags_messages(bag, topics, progress):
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


def read_topic(
    path: str | os.PathLike[str], topic: str, *, progress: Progress | None = None
) -> list[tuple[int, Any]]:
    """Return ``(log_time_ns, message)`` for every message of ``topic``, deserialised by rosbags."""
    bag = open_bag(path)
    if topic not in bag.topics:
        raise BagError(
            f"{bag.path} has no topic {topic}; its topics: {', '.join(sorted(bag.topics)) or 'none'}"
        )
    return list(_rosbags_messages(bag, [topic], progress))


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
