"""
A rosbag2 bag recorder (MCAP storage) fed with already-serialised CDR messages.

The caller's loop only appends to a queue; a writer thread moves the messages into small
zstd chunks of an MCAP file, in batches, and closes the open chunk and flushes the file at
least every ``flush_interval_s`` of wall time and whenever the messages not yet in the file
span ``max_unflushed_ns`` of log time, so a recording killed with SIGKILL loses at most that
much and stays recoverable with ``bag.recover.recover_bag``.

Backpressure: the queue has a bound in bytes (``max_queued_bytes``) and in log time
(``max_unflushed_ns``: from the oldest message not yet in the file to the newest queued). A
producer that can wait (a simulation running as fast as possible) calls ``wait_for_room``
before producing more, so it runs exactly as fast as the recorder keeps up and nothing is
dropped. ``write`` itself never blocks: beyond ``max_queued`` messages, or once the file
cannot be written (disk full), a message is dropped and counted. ``close()``
writes the MCAP summary and footer, then ``metadata.yaml`` as rosbag2 (format version 9)
does, with the true message counts.
"""

from __future__ import annotations

import collections
import functools
import json
import operator
import os
import struct
import threading
import time
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import yaml
from mcap.opcode import Opcode
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, IndexType, Writer

from bistable_sim.bag.errors import BagError
from bistable_sim.bag.schemas import MESSAGE_ENCODING, SCHEMA_ENCODING, mcap_schema, type_hash

ROSBAG2_VERSION = 9
ROS_DISTRO = "kilted"
METADATA_NAME = "bistable_sim"
_COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
_WAKE_S = 0.01
_BATCH = 2048
"""Messages moved into the MCAP writer between two updates of the counters and flush checks."""


def writer_library() -> str:
    """Return the MCAP header's library string: bistable_sim's and mcap's versions."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("bistable_sim")
    except PackageNotFoundError:
        ours = "unknown"
    return f"bistable_sim-{ours}; mcap-python-{version('mcap')}"


def qos_profile_yaml(
    *,
    history: str = "keep_last",
    depth: int = 10,
    reliability: str = "reliable",
    durability: str = "volatile",
) -> str:
    """
    Return one offered QoS profile as the YAML text rosbag2 (Jazzy and later) stores per topic.

    Deadline, lifespan and liveliness lease are "infinite" (rosbag2's ``2147483647 s +
    4294967295 ns``), liveliness automatic.
    """
    infinite = {"sec": 2147483647, "nsec": 4294967295}
    profile = {
        "history": history,
        "depth": depth,
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(infinite),
        "lifespan": dict(infinite),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(infinite),
        "avoid_ros_namespace_conventions": False,
    }
    return yaml.safe_dump([profile], sort_keys=False).strip()


def _parse_qos(qos_profile: str) -> list[dict[str, Any]]:
    if not qos_profile:
        return []
    try:
        parsed = yaml.safe_load(qos_profile)
    except yaml.YAMLError as err:
        raise BagError(f"qos_profile must be rosbag2 QoS YAML (a list of profiles): {err}") from err
    if not isinstance(parsed, list) or not all(isinstance(p, dict) for p in parsed):
        raise BagError(f"qos_profile must be YAML for a list of QoS profile mappings, got {qos_profile!r}")
    return parsed


# Every index but attachments: the recorder writes none, and an empty group must not get a Summary Offset.
_INDEX_TYPES = IndexType.ALL & ~IndexType.ATTACHMENT


def _omit_empty_groups(writer: Writer, *, schemas: bool, messages: bool) -> None:
    """
    Keep ``writer.finish()`` from writing Summary Offset records for groups it has nothing for.

    mcap 1.6.0's ``Writer.finish`` writes a Summary Offset for every group it is configured
    for, even an empty one (an independent validator reports that as an error); its options
    are fixed at construction, so the groups known to be empty at the end are switched off
    here: schemas and channels when no topic was declared, the chunk index when no message
    was written. ``test_bag_recorder`` reads every summary offset back to check this.
    """
    if not schemas:
        writer._Writer__repeat_schemas = False  # type: ignore[attr-defined]
        writer._Writer__repeat_channels = False  # type: ignore[attr-defined]
    if not messages:
        writer._Writer__index_types &= ~IndexType.CHUNK  # type: ignore[attr-defined]


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
"""A Message record up to its data: opcode, record length, channel id, sequence, log and publish time."""


def _fill_records(records: np.ndarray, channel_id: int, data: bytes | memoryview, size: int, log: Any, pub: Any,
                  sequence: int) -> None:
    """Fill ``records`` (``_message_dtype(size)``) as the Message records of a block: message ``i``'s data ``data[i*size:(i+1)*size]``."""
    count = len(records)
    records["opcode"] = Opcode.MESSAGE
    records["length"] = 22 + size
    records["channel_id"] = channel_id
    records["sequence"] = np.arange(sequence, sequence + count, dtype=np.uint32)
    records["log_time"] = log
    records["publish_time"] = pub
    records["data"] = np.frombuffer(data, dtype=f"V{size}", count=count)


class _Interleaved:
    """A queued ``write_interleaved`` item: the block's log times, its events, their counts."""

    __slots__ = (
        "count",
        "event_bytes",
        "event_times",
        "event_topic",
        "first_ns",
        "payloads",
        "positions",
        "size",
        "times",
    )

    def __init__(self, times: np.ndarray, size: int, event_topic: str, positions: list[int], payloads: list[bytes],
                 event_times: list[int], first_ns: int) -> None:
        self.times, self.size, self.event_topic = times, size, event_topic
        self.positions, self.payloads, self.event_times = positions, payloads, event_times
        self.first_ns = first_ns
        self.count = len(times) + len(payloads)
        self.event_bytes = sum(map(len, payloads))


@functools.cache
def _message_dtype(size: int) -> np.dtype:
    """Return the dtype of one Message record whose data has ``size`` bytes (packed, as the file holds it)."""
    return np.dtype([("opcode", "u1"), ("length", "<u8"), ("channel_id", "<u2"), ("sequence", "<u4"),
                     ("log_time", "<u8"), ("publish_time", "<u8"), ("data", f"V{size}")])


class _ChunkWriter(Writer):
    """
    mcap's ``Writer`` (mcap 1.6.0) with the chunks built here: messages laid out as records by numpy, many at once.

    ``add_message`` and ``add_block`` (many messages of one channel with data of one size) only
    take note; ``commit`` (which ``flush``, ``finish`` and channel or schema registration call
    first) lays out every message noted so far as Message records in one buffer and cuts it
    into chunks: as by mcap's writer, a chunk is closed after the message that takes it past
    ``chunk_size``. Schema and channel records go into the open chunk. Closing a chunk writes
    the Chunk record and one Message Index per channel (in the order of their first message in
    the chunk) and adds the chunk to the summary's index and statistics, which ``finish``
    writes. The file is the one mcap's writer makes of the same messages (the conformance
    tests check it); the recorder's tests compare the file written message by message with
    the one written in blocks, byte for byte.
    """

    def __init__(self, stream: Any, *, chunk_size: int, compression: CompressionType,
                 index_types: IndexType) -> None:
        super().__init__(stream, chunk_size=chunk_size, compression=compression, index_types=index_types)
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._parts: list[bytes | memoryview] = []
        self._size = 0
        self._count = 0
        self._start = 0
        self._end = 0
        self._index: dict[int, list[np.ndarray]] = {}
        # noted, not yet laid out: (channel_id, data, size, log time(s), publish time(s), first sequence, count or 0 for one)
        self._pending: list[tuple[int, Any, int, Any, Any, int, int]] = []
        if compression == CompressionType.ZSTD:
            import zstandard

            # level 1: the ratio of the default level 3 on these records (44 % against 44 %) in 60 % of the time
            self._compress = zstandard.ZstdCompressor(level=1).compress
            self._compression_name = "zstd"
        elif compression == CompressionType.LZ4:
            import lz4.frame

            self._compress = lz4.frame.compress
            self._compression_name = "lz4"
        else:
            self._compress = bytes
            self._compression_name = ""

    def _take_builder_records(self) -> None:
        """Move what mcap's chunk builder holds (schema, channel records) into the open chunk."""
        data = self._Writer__chunk_builder.record_writer.end()  # type: ignore[attr-defined]
        if data:
            self._parts.append(data)
            self._size += len(data)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema (its record goes into the open chunk, after the messages noted so far)."""
        self.commit()
        schema_id = super().register_schema(name, encoding, data)
        self._take_builder_records()
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] = {}) -> int:  # noqa: B006 - mcap's own signature
        """Register a channel (its record goes into the open chunk, after the messages noted so far)."""
        self.commit()
        channel_id = super().register_channel(topic, message_encoding, schema_id, metadata)
        self._take_builder_records()
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Note one message (laid out by the next ``commit``)."""
        self._pending.append((channel_id, data, len(data), log_time, publish_time, sequence, 0))

    def add_block(self, channel_id: int, data: bytes | memoryview, size: int, log_times: np.ndarray,
                  publish_times: np.ndarray, first_sequence: int) -> None:
        """
        Note ``len(log_times)`` messages of ``channel_id``, message ``i``'s data ``data[i*size:(i+1)*size]``.

        Sequence numbers count on from ``first_sequence``; times are non-negative int64 [ns].
        """
        if len(log_times):
            self._pending.append((channel_id, data, size, log_times, publish_times, first_sequence, len(log_times)))

    def add_interleaved(self, channel_id: int, data: bytes | memoryview, size: int, log_times: np.ndarray,
                        publish_times: np.ndarray, first_sequence: int, event_channel_id: int,
                        positions: list[int], payloads: list[bytes], event_log_times: list[int],
                        event_publish_times: list[int], first_event_sequence: int) -> None:
        """
        Note a block (``add_block``) with messages of ``event_channel_id`` between its messages.

        Event ``i`` (``payloads[i]``, sequence ``first_event_sequence + i``) goes after the first
        ``positions[i]`` messages of the block (non-decreasing positions): the same records as
        ``add_block`` of each run of the block and ``add_message`` of each event in that order.
        """
        self._pending.append((channel_id, data, size, log_times, publish_times, first_sequence, -1,
                              (event_channel_id, positions, payloads, event_log_times, event_publish_times,
                               first_event_sequence)))

    def commit(self) -> None:
        """Lay out the messages noted so far as records in the open chunk, closing chunks on the way."""
        pending, self._pending = self._pending, []
        group: list[tuple[Any, ...]] = []
        for item in pending:
            if item[6] >= 0:
                group.append(item)
                continue
            if group:
                self._lay_out(group)
                group = []
            self._lay_out_interleaved(item)
        if group:
            self._lay_out(group)

    def _lay_out(self, pending: list[tuple[Any, ...]]) -> None:
        """Lay out noted messages and blocks (``add_message``, ``add_block``) as records in the open chunk."""
        counts = np.array([max(1, p[6]) for p in pending], dtype=np.int64)
        widths = np.array([31 + p[2] for p in pending], dtype=np.int64)
        item_bytes = counts * widths
        item_ends = np.cumsum(item_bytes)
        total = int(item_ends[-1])
        n = int(counts.sum())
        out = np.empty(total, dtype=np.uint8)
        raw = memoryview(out)
        logs = np.empty(n, dtype=np.uint64)
        channels = np.empty(n, dtype=np.uint16)
        m = 0
        offset = 0
        for (channel_id, data, size, log, pub, sequence, count), nbytes in zip(pending, item_bytes.tolist(),
                                                                                strict=True):
            if count == 0:
                _MESSAGE_HEAD.pack_into(raw, offset, Opcode.MESSAGE, 22 + size, channel_id, sequence, log, pub)
                if size:
                    out[offset + 31:offset + nbytes] = np.frombuffer(data, np.uint8)
                logs[m] = log
                channels[m] = channel_id
                m += 1
            else:
                records = out[offset:offset + nbytes].view(_message_dtype(size))
                _fill_records(records, channel_id, data, size, log, pub, sequence)
                logs[m:m + count] = log
                channels[m:m + count] = channel_id
                m += count
            offset += nbytes
        self._place(raw, channels, logs, np.repeat(widths, counts))

    def _lay_out_interleaved(self, item: tuple[Any, ...]) -> None:
        """
        Lay out one ``add_interleaved`` item as records in the open chunk.

        The block's records are built at once (as ``_lay_out`` builds a block's), the events'
        one by one, and the runs of the block and the events are joined in their order.
        """
        channel_id, data, size, log, pub, sequence, _, events = item
        event_channel, positions, payloads, event_logs, event_pubs, event_sequence = events
        count = len(log)
        records = np.empty(count, dtype=_message_dtype(size))
        _fill_records(records, channel_id, data, size, log, pub, sequence)
        block = memoryview(records.view(np.uint8))
        width = 31 + size
        parts: list[bytes | memoryview] = []
        head = _MESSAGE_HEAD.pack
        lo = 0
        for i, position in enumerate(positions):
            if position > lo:
                parts.append(block[lo * width:position * width])
                lo = position
            payload = payloads[i]
            parts.append(head(Opcode.MESSAGE, 22 + len(payload), event_channel, event_sequence + i,
                              event_logs[i], event_pubs[i]))
            parts.append(payload)
        if count > lo:
            parts.append(block[lo * width:])
        raw = memoryview(b"".join(parts))
        where = np.asarray(positions, dtype=np.intp)
        logs = np.insert(np.asarray(log, dtype=np.uint64), where, np.asarray(event_logs, dtype=np.uint64))
        channels = np.insert(np.full(count, channel_id, dtype=np.uint16), where, np.uint16(event_channel))
        widths = np.insert(np.full(count, width, dtype=np.int64), where,
                           np.fromiter(map(len, payloads), dtype=np.int64, count=len(payloads)) + 31)
        self._place(raw, channels, logs, widths)

    def _place(self, raw: memoryview, channels: np.ndarray, logs: np.ndarray, widths: np.ndarray) -> None:
        """Append laid-out records (``widths`` bytes each) to the open chunk, closing it after the one that takes it past chunk_size."""
        n = len(widths)
        ends = np.cumsum(widths)
        starts = ends - widths
        first, base = 0, 0
        while first < n:
            # as mcap's writer: the chunk closes after the message that takes it past chunk_size
            last = max(first, int(np.searchsorted(ends, base + self._chunk_size - self._size, side="right")))
            stop = min(last + 1, n)
            end = int(ends[stop - 1])
            self._take(raw[base:end], channels[first:stop], logs[first:stop], starts[first:stop] - base)
            if last < n:
                self._close_chunk()
            first, base = stop, end

    def _take(self, records: memoryview, channels: np.ndarray, logs: np.ndarray, offsets: np.ndarray) -> None:
        """Append laid-out records to the open chunk: their bytes, index entries (offsets within ``records``) and counts."""
        stats = self._Writer__statistics  # type: ignore[attr-defined]
        log_min, log_max = int(logs.min()), int(logs.max())
        count = len(logs)
        stats.message_start_time = log_min if stats.message_count == 0 else min(log_min, stats.message_start_time)
        stats.message_end_time = max(log_max, stats.message_end_time)
        stats.message_count += count
        self._start = log_min if self._count == 0 else min(self._start, log_min)
        self._end = max(self._end, log_max)
        self._count += count
        position = offsets.astype(np.uint64) + np.uint64(self._size)
        if channels[0] == channels[-1] and (count < 3 or bool(np.all(channels == channels[0]))):
            order: list[int] = [int(channels[0])]
            masks = None
        else:
            ids, firsts = np.unique(channels, return_index=True)
            order = ids[np.argsort(firsts)].tolist()
            masks = True
        for channel_id in order:
            if masks is None:
                entries = np.empty((count, 2), dtype="<u8")
                entries[:, 0] = logs
                entries[:, 1] = position
            else:
                mask = channels == channel_id
                entries = np.empty((int(np.count_nonzero(mask)), 2), dtype="<u8")
                entries[:, 0] = logs[mask]
                entries[:, 1] = position[mask]
            stats.channel_message_counts[channel_id] += len(entries)
            self._index.setdefault(channel_id, []).append(entries)
        self._parts.append(records)
        self._size += len(records)

    def _close_chunk(self) -> None:
        """Write the open chunk (if it holds a message) and its message indexes; add it to the summary."""
        if self._count == 0:
            return
        data = b"".join(self._parts)
        compressed = self._compress(data)
        name = self._compression_name.encode()
        head = struct.pack("<QQQI", self._start, self._end, len(data), zlib.crc32(data))
        body_length = len(head) + 4 + len(name) + 8 + len(compressed)
        self._Writer__flush()  # type: ignore[attr-defined]
        stream = self._stream
        chunk_start = stream.tell()
        out = [struct.pack("<BQ", Opcode.CHUNK, body_length), head, struct.pack("<I", len(name)), name,
               struct.pack("<Q", len(compressed)), compressed]
        index_start = chunk_start + 9 + body_length
        offsets: dict[int, int] = {}
        position = index_start
        if self._Writer__index_types & IndexType.MESSAGE:  # type: ignore[attr-defined]
            for channel_id, entries in self._index.items():
                table = np.concatenate(entries) if len(entries) > 1 else entries[0]
                record = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + table.nbytes, channel_id, table.nbytes)
                offsets[channel_id] = position
                out += [record, table.tobytes()]
                position += len(record) + table.nbytes
        stream.write(b"".join(out))  # one write: the chunk and its indexes
        self._Writer__chunk_indices.append(ChunkIndex(  # type: ignore[attr-defined]
            message_start_time=self._start, message_end_time=self._end, chunk_start_offset=chunk_start,
            chunk_length=9 + body_length, message_index_offsets=offsets, message_index_length=position - index_start,
            compression=self._compression_name, compressed_size=len(compressed), uncompressed_size=len(data)))
        self._Writer__statistics.chunk_count += 1  # type: ignore[attr-defined]
        self._parts, self._size, self._count, self._start, self._end = [], 0, 0, 0, 0
        self._index = {}

    def flush(self) -> None:
        """Lay out what is noted, close the open chunk and flush the file (as ``Writer.flush``)."""
        self.commit()
        self._close_chunk()
        super().flush()

    def finish(self) -> None:
        """Lay out what is noted, close the open chunk, then write the summary and footer (as ``Writer.finish``)."""
        self.commit()
        self._close_chunk()
        super().finish()


def _check_message(data: object, log_ns: object, pub_ns: object) -> str:
    """Return why a queued message cannot be written ("" if it can): checked before it touches the file."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        return f"data must be bytes, got {type(data).__name__}"
    for name, value in (("log_time_ns", log_ns), ("publish_time_ns", pub_ns)):
        try:
            number = operator.index(value)
        except TypeError:
            return f"{name} must be an integer number of nanoseconds, got {value!r}"
        if not 0 <= number < 2**64:
            return f"{name} must be in [0, 2**64) ns, got {number}"
    return ""


@dataclass
class TopicRecord:
    """One recorded topic as ``metadata.yaml`` lists it; ``qos_profile`` is rosbag2 QoS YAML text."""

    name: str
    msgtype: str
    qos_profile: str
    type_hash: str
    count: int = 0
    channel_id: int = 0
    last_log_ns: int = 0


@dataclass
class FileRecord:
    """One MCAP file of a bag: its name in the folder, message count and log-time range [ns]."""

    name: str
    count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None


def bagfile_information(
    topics: list[TopicRecord], files: list[FileRecord], custom_data: Mapping[str, str]
) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` mapping (format version 9, MCAP storage) of a bag."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    duration = max(ends) - start if ends else 0

    def span(f: FileRecord) -> dict[str, Any]:
        first = f.start_ns if f.start_ns is not None else 0
        last = f.end_ns if f.end_ns is not None else first
        return {
            "starting_time": {"nanoseconds_since_epoch": first},
            "duration": {"nanoseconds": last - first},
        }

    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(t.count for t in topics),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": _parse_qos(t.qos_profile),
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.name for f in files],
        "files": [{"path": f.name, **span(f), "message_count": f.count} for f in files],
        "custom_data": dict(custom_data),
        "ros_distro": ROS_DISTRO,
    }


def metadata_text(info: Mapping[str, Any], *, inner: bool = False) -> str:
    """Return ``info`` as YAML: the whole ``metadata.yaml`` or (``inner``) the MCAP ``rosbag2`` record's text."""
    return yaml.safe_dump(
        dict(info) if inner else {"rosbag2_bagfile_information": dict(info)}, sort_keys=False
    )


def write_metadata_yaml(folder: Path, info: Mapping[str, Any]) -> None:
    """Write ``folder/metadata.yaml`` atomically (a temporary file, then a rename)."""
    tmp = folder / "metadata.yaml.tmp"
    tmp.write_text(metadata_text(info), encoding="utf-8")
    tmp.replace(folder / "metadata.yaml")


class BagRecorder:
    """
    Record serialised ROS 2 messages into a rosbag2 bag folder with one MCAP file.

    ``folder`` must not exist yet, or be empty; the MCAP file is ``<folder>/<name>_0.mcap``.
    ``custom_data`` (str to str) goes to ``metadata.yaml`` and to an MCAP metadata record named
    ``bistable_sim`` written at the start of the file. ``chunk_size`` is the uncompressed chunk
    size in bytes at which a chunk is closed; ``flush_interval_s`` the longest wall time the
    open chunk stays in memory; ``max_queued`` the queue length beyond which ``write`` drops
    messages (counted in ``status()``) rather than grow without bound; ``max_queued_bytes``
    and ``max_unflushed_ns`` (None: no bound in time) the bounds ``wait_for_room`` waits for
    (see the module docstring). ``producer_writes``: the producer calls ``write_queued`` after
    each of its steps and the queue goes into the file when a flush is due, several steps' records
    at once (the thread looks in once per ``flush_interval_s``, or when woken); the file holds the
    same records, flushed at the same instants: what a SIGKILL may lose is bounded as without it.

    Use it as a context manager or call ``close()``; without it the file has no footer and
    needs ``recover_bag``, exactly as after SIGKILL.
    """

    def __init__(
        self,
        folder: str | os.PathLike[str],
        *,
        custom_data: Mapping[str, str] | None = None,
        chunk_size: int = 32 * 1024,
        compression: str = "zstd",
        flush_interval_s: float = 0.05,
        max_queued: int = 1_000_000,
        max_queued_bytes: int = 64 * 1024 * 1024,
        max_unflushed_ns: int | None = None,
        producer_writes: bool = False,
    ) -> None:
        self.folder = Path(folder)
        self.producer_writes = bool(producer_writes)
        if compression not in _COMPRESSIONS:
            raise BagError(f"compression must be one of {', '.join(_COMPRESSIONS)}, got {compression!r}")
        if not 1024 <= chunk_size <= 64 * 1024 * 1024:
            raise BagError(f"chunk_size must be in [1024, 67108864] bytes, got {chunk_size}")
        if not 0.001 <= flush_interval_s <= 10.0:
            raise BagError(f"flush_interval_s must be in [0.001, 10], got {flush_interval_s}")
        if max_queued < 1:
            raise BagError(f"max_queued must be at least 1, got {max_queued}")
        if not 1024 <= max_queued_bytes <= 2**40:
            raise BagError(f"max_queued_bytes must be in [1024, 2**40], got {max_queued_bytes}")
        if max_unflushed_ns is not None and not 1 <= max_unflushed_ns <= 2**63 - 1:
            raise BagError(f"max_unflushed_ns must be a positive number of ns or None, got {max_unflushed_ns}")
        self.custom_data = dict(custom_data or {})
        bad = {k: v for k, v in self.custom_data.items() if not (isinstance(k, str) and isinstance(v, str))}
        if bad:
            raise BagError(f"custom_data keys and values must be str, got {bad!r}")
        if self.folder.exists() and (not self.folder.is_dir() or any(self.folder.iterdir())):
            raise BagError(f"bag folder {self.folder} already exists and is not an empty folder")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / f"{self.folder.name}_0.mcap"
        self.compression = compression
        self.flush_interval_s = flush_interval_s
        self.max_queued = max_queued
        self.max_queued_bytes = max_queued_bytes
        self.max_unflushed_ns = max_unflushed_ns

        self._stream = self.path.open("xb")
        self._writer = _ChunkWriter(self._stream, chunk_size=chunk_size, compression=_COMPRESSIONS[compression],
                                    index_types=_INDEX_TYPES)
        self._writer.start(profile="ros2", library=writer_library())
        if self.custom_data:
            self._writer.add_metadata(METADATA_NAME, self.custom_data)
        self._writer.flush()

        self._lock = threading.Lock()
        # (topic, data, log_ns, publish_ns) per message; (topic, data, log_ns array, size) per block
        self._queue: collections.deque[tuple[str, Any, Any, int]] = collections.deque()
        self._queued_messages = 0
        # Messages queued, taken from the queue (written or dropped), and taken before the last flush.
        self._accepted = 0
        self._taken = 0
        self._settled = 0
        self._wake = threading.Event()
        self._topics: dict[str, TopicRecord] = {}
        self._schemas: dict[str, int] = {}
        self._written = 0
        self._flushed = 0
        self._bytes = 0
        self._dropped = 0
        self._retimed = 0
        self._errors = 0
        self._last_error = ""
        self._fatal = ""
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._stopping = False
        self._closed = False
        self._count_lock = threading.Lock()
        self._room = threading.Condition(self._count_lock)
        self._queued_bytes = 0
        self._newest_queued_ns: int | None = None
        self._unflushed_from_ns: int | None = None
        self._last_flush = time.monotonic()
        self._producer_seen = 0.0
        self._thread = threading.Thread(
            target=self._run, name=f"BagRecorder({self.folder.name})", daemon=True
        )
        self._thread.start()

    def __enter__(self) -> BagRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def add_topic(self, topic: str, msgtype: str, *, qos_profile: str = "") -> None:
        """
        Declare ``topic`` carrying ``msgtype`` (e.g. ``std_msgs/msg/Float64``) before writing to it.

        ``qos_profile`` is the offered QoS as rosbag2 YAML (see ``qos_profile_yaml``); empty
        means unknown. Adding a topic again with the same type does nothing; with another
        type, or an unknown type, raises ``BagError``.
        """
        if not topic.startswith("/"):
            raise BagError(f"topic must be an absolute name starting with '/', got {topic!r}")
        _parse_qos(qos_profile)
        with self._lock:
            if self._closed or self._stopping:
                raise BagError(f"recorder of {self.folder} is closed")
            known = self._topics.get(topic)
            if known is not None:
                if known.msgtype != msgtype:
                    raise BagError(f"topic {topic} already recorded as {known.msgtype}, got {msgtype}")
                return
            schema_text = mcap_schema(msgtype)
            digest = type_hash(msgtype)
            schema_id = self._schemas.get(msgtype)
            if schema_id is None:
                schema_id = self._writer.register_schema(
                    msgtype, SCHEMA_ENCODING, schema_text.encode("utf-8")
                )
                self._schemas[msgtype] = schema_id
            channel_id = self._writer.register_channel(
                topic,
                MESSAGE_ENCODING,
                schema_id,
                {"offered_qos_profiles": qos_profile, "topic_type_hash": digest},
            )
            self._topics[topic] = TopicRecord(topic, msgtype, qos_profile, digest, channel_id=channel_id)

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """
        Queue one serialised message (CDR bytes, not to be mutated afterwards) for ``topic``.

        Never blocks and never raises. Dropped, counted in ``status()`` and reported in
        ``last_error``: a message for an undeclared topic, with a time that is not an integer in
        [0, 2**64) ns or data that is not bytes (the recording goes on); a message after
        ``close()``, beyond ``max_queued``, or after a failed file write (disk full: the
        recording stops, ``recover_bag`` restores what reached the file). ``log_time_ns`` is
        the bag's time line (receive time); ``publish_time_ns`` (send time) defaults to it.
        As rosbag2 writes them, a channel's log times never decrease (an earlier one is
        written as the channel's latest, counted in ``messages_retimed``) and the publish time
        is at most the log time.
        """
        if self._stopping or self._fatal or topic not in self._topics or self._queued_messages >= self.max_queued:
            self._drop(topic)
            return
        with self._count_lock:
            self._queued_messages += 1
            self._accepted += 1
            try:
                self._queued_bytes += len(data)
            except TypeError:
                pass  # not bytes: rejected (and counted) by the writer thread
            if isinstance(log_time_ns, int) and (self._newest_queued_ns is None or log_time_ns > self._newest_queued_ns):
                self._newest_queued_ns = log_time_ns
            self._queue.append(
                (topic, data, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns)
            )

    def write_block(self, topic: str, data: bytes, size: int, log_times_ns: np.ndarray) -> None:
        """
        Queue ``len(log_times_ns)`` serialised messages of ``topic`` at once: message ``i`` is ``data[i*size:(i+1)*size]``.

        For a run of messages of one size (``cdr.encode_buffer``'s SliderStates): the same as
        ``write`` of each in turn, publish time = log time, written to the file as one block of
        records. Never blocks and never raises; dropped and counted as ``write`` drops (all of
        them when the data is not ``len(log_times_ns) * size`` bytes or a time is not an
        integer in [0, 2**63) ns). ``data`` must not be mutated afterwards.
        """
        count = len(log_times_ns)
        if count == 0:
            return
        if (self._stopping or self._fatal or topic not in self._topics
                or self._queued_messages + count > self.max_queued):
            self._drop(topic, count)
            return
        times = np.asarray(log_times_ns)
        problem = ""
        if not isinstance(data, (bytes, bytearray, memoryview)) or not isinstance(size, int) or size < 1:
            problem = f"block data must be bytes with a positive size, got {type(data).__name__} and {size!r}"
        elif len(data) != count * size:
            problem = f"block data must be {count} x {size} bytes, got {len(data)}"
        elif times.dtype.kind not in "iu" or times.ndim != 1 or times.min() < 0 or times.max() > 2**63 - 1:
            problem = "block log times must be a 1-d array of integers in [0, 2**63) ns"
        if problem:
            self._reject(f"{topic}: {problem}", count)
            return
        times = times.astype(np.int64)
        with self._count_lock:
            self._queued_messages += count
            self._accepted += count
            self._queued_bytes += len(data)
            newest = int(times.max())
            if self._newest_queued_ns is None or newest > self._newest_queued_ns:
                self._newest_queued_ns = newest
            self._queue.append((topic, data, times, size))

    def write_interleaved(self, topic: str, data: bytes, size: int, log_times_ns: np.ndarray, event_topic: str,
                          events: list[tuple[int, bytes, int]]) -> None:
        """
        Queue a block (``write_block``) of ``topic`` with messages of ``event_topic`` between its messages.

        ``events``: ``(position, data, log_time_ns)`` in order, non-decreasing positions, each
        going after the first ``position`` messages of the block (``sim.records.EncodedOutput``).
        The same as ``write_block`` of each run of the block and ``write`` of each event, in
        that order (the same file, byte for byte), taken from the queue and written as one
        item. Never blocks and never raises; whatever ``write_block`` or ``write`` would drop
        (a bad block or event, no room) is queued piece by piece, and dropped and counted as
        they drop it.
        """
        count = len(log_times_ns)
        if not events or not count:
            self._write_pieces(topic, data, size, log_times_ns, event_topic, events)
            return
        total = count + len(events)
        if (self._stopping or self._fatal or topic not in self._topics or event_topic not in self._topics
                or self._queued_messages + total > self.max_queued):
            self._write_pieces(topic, data, size, log_times_ns, event_topic, events)
            return
        times = np.asarray(log_times_ns)
        positions = [e[0] for e in events]
        payloads = [e[1] for e in events]
        event_times = [e[2] for e in events]
        try:
            stamps = np.array(event_times)
            ordered = np.array(positions)
        except (TypeError, ValueError, OverflowError):
            stamps = ordered = np.zeros(0)
        if (not isinstance(data, (bytes, bytearray, memoryview)) or not isinstance(size, int) or size < 1
                or len(data) != count * size or times.dtype.kind not in "iu" or times.ndim != 1
                or times.min() < 0 or times.max() > 2**63 - 1
                or stamps.dtype.kind not in "iu" or ordered.dtype.kind not in "iu" or len(stamps) != len(events)
                or stamps.min() < 0 or stamps.max() > 2**63 - 1
                or ordered[0] < 0 or ordered[-1] > count or bool(np.any(np.diff(ordered) < 0))
                or not all(type(p) is bytes for p in payloads)):
            self._write_pieces(topic, data, size, log_times_ns, event_topic, events)
            return
        times = times.astype(np.int64)
        item = _Interleaved(times, size, event_topic, positions, payloads, event_times,
                            event_times[0] if positions[0] == 0 else int(times[0]))
        with self._count_lock:
            self._queued_messages += total
            self._accepted += total
            self._queued_bytes += len(data) + sum(map(len, payloads))
            newest = max(int(times.max()), int(stamps.max()))
            if self._newest_queued_ns is None or newest > self._newest_queued_ns:
                self._newest_queued_ns = newest
            self._queue.append((topic, data, item, size))

    def _write_pieces(self, topic: str, data: bytes, size: int, log_times_ns: np.ndarray, event_topic: str,
                      events: list[tuple[int, bytes, int]]) -> None:
        """``write_interleaved`` piece by piece: ``write_block`` of each run, ``write`` of each event."""
        view = memoryview(data) if isinstance(data, (bytes, bytearray)) else data
        lo = 0
        for position, payload, stamp in events:
            if position > lo:
                self.write_block(topic, view[lo * size:position * size], size, log_times_ns[lo:position])
                lo = position
            self.write(event_topic, payload, stamp)
        if len(log_times_ns) > lo:
            self.write_block(topic, view[lo * size:], size, log_times_ns[lo:])

    def _has_room(self, messages: int = 1) -> bool:
        """
        Tell whether ``messages`` more fit the queue's bounds in messages, bytes and log time (call with ``_count_lock``).

        ``messages`` is capped at ``max_queued`` (so an empty queue always has room).
        """
        if self._queued_bytes >= self.max_queued_bytes:
            return False
        if self._queued_messages + min(messages, self.max_queued) > self.max_queued:
            return False
        if self.max_unflushed_ns is None or self._newest_queued_ns is None:
            return True
        oldest = self._oldest_unflushed_ns()
        return oldest is None or self._newest_queued_ns - oldest < self.max_unflushed_ns

    def _oldest_unflushed_ns(self) -> int | None:
        """Return the log time of the oldest message not yet in the file (in the writer, else the queue's first), or None (call with ``_count_lock``)."""
        oldest = self._unflushed_from_ns
        if oldest is None:
            try:
                oldest = self._queue[0][2]
            except IndexError:
                return None
            if isinstance(oldest, np.ndarray):
                oldest = int(oldest[0])
            elif isinstance(oldest, _Interleaved):
                oldest = oldest.first_ns
        return oldest if isinstance(oldest, int) else None

    def has_room(self, messages: int = 1) -> bool:
        """Tell whether a producer may queue ``messages`` more without waiting (the queue is within its bounds)."""
        with self._count_lock:
            return self._has_room(messages) or bool(self._fatal) or self._stopping

    def wait_for_room(self, timeout_s: float, messages: int = 1) -> bool:
        """
        Wait until ``messages`` more fit the queue's bounds (``max_queued``, ``max_queued_bytes``, ``max_unflushed_ns``).

        ``messages`` is capped at ``max_queued``: a producer writes blocks of at most that many.

        When the writer thread is not at work, the caller moves the queue into the file itself
        (and flushes it) instead of waiting for the thread. Returns True when there is room, or
        when waiting is pointless (the file cannot be
        written any more, or the recorder is closing: later messages are dropped and counted);
        False if ``timeout_s`` of wall time passed first.
        """
        deadline = time.monotonic() + max(0.0, timeout_s)
        with self._count_lock:
            if self._has_room(messages) or self._fatal or self._stopping:
                return True
        if self._lock.acquire(blocking=False):
            # The writer thread is not at work: do its work here (no hand-over between threads,
            # which would cost more than the writing when the producer runs flat out).
            try:
                if not (self._closed or self._stopping):
                    self._write_out()
            finally:
                self._lock.release()
            with self._count_lock:
                if self._has_room(messages) or self._fatal or self._stopping:
                    return True
        self._wake.set()
        with self._room:
            while not (self._has_room(messages) or self._fatal or self._stopping):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._room.wait(min(remaining, _WAKE_S))
            return True

    def mark(self) -> int:
        """Return a mark of the messages queued so far (for ``in_file``)."""
        with self._count_lock:
            return self._accepted

    def in_file(self, mark: int) -> bool:
        """Tell whether every message queued before ``mark()`` returned ``mark`` is in the file (or dropped, counted)."""
        with self._count_lock:
            return self._settled >= mark or bool(self._fatal) or self._closed

    def wake(self) -> None:
        """Have the writer thread start on the queue now rather than at its next periodic wake-up."""
        self._wake.set()

    def sync(self, timeout_s: float) -> bool:
        """
        Put everything queued so far into the file (chunks closed, file flushed) before returning.

        Done here when the writer thread is not at work, else once it is done (at most
        ``timeout_s`` of wall time waiting for it). Returns True when done (or pointless: the
        file cannot be written, the recorder is closed), False on the timeout: a producer that
        syncs before it publishes never has published what the file lacks.
        """
        if not self._lock.acquire(timeout=max(0.0, timeout_s)):
            return False
        try:
            if not self._closed:
                self._write_out()
        finally:
            self._lock.release()
        return True

    def _drop(self, topic: str, count: int = 1) -> None:
        with self._count_lock:
            self._dropped += count
            if self._stopping or self._fatal:
                return
            self._errors += count
            if topic not in self._topics:
                self._last_error = f"write to undeclared topic {topic}"
            else:
                self._last_error = f"queue full ({self.max_queued} messages): the writer cannot keep up"

    def _reject(self, message: str, count: int = 1) -> None:
        with self._count_lock:
            self._dropped += count
            self._errors += count
            self._last_error = message

    def status(self) -> dict[str, Any]:
        """
        Report the recorder's state for diagnostics.

        Keys: ``path`` (MCAP file), ``messages_written`` (handed to the MCAP writer),
        ``messages_flushed`` (in closed chunks, in the file), ``messages_queued``,
        ``messages_dropped``, ``messages_retimed`` (logged at their channel's latest log time
        because theirs was earlier: log times never decrease within a channel),
        ``bytes_queued`` (payload bytes waiting), ``bytes_written`` (payload bytes), ``file_bytes``, ``errors``,
        ``last_error`` (the latest problem, "" if none), ``write_failed`` (the file could not be
        written: the recording stopped), ``closed``, ``topics`` (message count per topic).
        """
        with self._count_lock:
            return {
                "path": str(self.path),
                "messages_written": self._written,
                "messages_flushed": self._flushed,
                "messages_queued": self._queued_messages,
                "bytes_queued": self._queued_bytes,
                "messages_dropped": self._dropped,
                "messages_retimed": self._retimed,
                "bytes_written": self._bytes,
                "file_bytes": self.path.stat().st_size if self.path.exists() else 0,
                "errors": self._errors,
                "last_error": self._last_error,
                "write_failed": bool(self._fatal),
                "closed": self._closed,
                "topics": {t.name: t.count for t in self._topics.values()},
            }

    def _fail(self, err: BaseException) -> None:
        with self._count_lock:
            self._errors += 1
            self._fatal = self._fatal or f"writing {self.path} failed: {err}"
            self._last_error = self._fatal

    def _drain(self, limit: int | None = None) -> int:
        """Move up to ``limit`` (None: all) queued messages into the MCAP writer; return how many."""
        moved = 0
        taken = 0
        taken_bytes = 0
        first_ns = None
        queue, topics, writer = self._queue, self._topics, self._writer
        count_lock = self._count_lock
        while queue and (limit is None or taken < limit):
            try:
                topic, data, log_ns, pub_ns = queue.popleft()
            except IndexError:
                break
            if isinstance(log_ns, _Interleaved):
                block = self._drain_interleaved(topic, data, log_ns, pub_ns)
                taken += log_ns.count
                taken_bytes += len(data) + log_ns.event_bytes
                if block is not None:
                    moved += log_ns.count
                    if first_ns is None:
                        first_ns = block
                continue
            if isinstance(log_ns, np.ndarray):
                block = self._drain_block(topic, data, log_ns, pub_ns)
                taken += len(log_ns)
                taken_bytes += len(data)
                if block is not None:
                    moved += len(log_ns)
                    if first_ns is None:
                        first_ns = block
                continue
            with count_lock:
                self._queued_messages -= 1
                self._taken += 1
            taken += 1
            if isinstance(data, (bytes, bytearray, memoryview)):
                taken_bytes += len(data)
            if self._fatal:
                with self._count_lock:
                    self._dropped += 1
                continue
            problem = _check_message(data, log_ns, pub_ns)
            if problem:
                self._reject(f"{topic}: {problem}")
                continue
            log_ns, pub_ns = operator.index(log_ns), operator.index(pub_ns)
            entry = topics[topic]
            # As rosbag2 writes them: log (receive) times never decrease within a channel and a
            # message is never published after it is logged.
            if log_ns < entry.last_log_ns:
                log_ns = entry.last_log_ns
                self._retimed += 1
            pub_ns = min(pub_ns, log_ns)
            try:
                writer.add_message(entry.channel_id, log_ns, data, pub_ns, entry.count)
            except Exception as err:  # disk full and other I/O failures: a status, never the caller's crash
                self._fail(err)
                with self._count_lock:
                    self._dropped += 1
                continue
            entry.count += 1
            entry.last_log_ns = log_ns
            moved += 1
            self._bytes += len(data)
            if first_ns is None:
                first_ns = log_ns
            if self._start_ns is None or log_ns < self._start_ns:
                self._start_ns = log_ns
            if self._end_ns is None or log_ns > self._end_ns:
                self._end_ns = log_ns
        if moved:
            try:
                writer.commit()  # the records of all moved here, laid out at once (chunks closed on the way)
            except Exception as err:  # disk full and other I/O failures: a status, never the caller's crash
                self._fail(err)
                with self._count_lock:
                    self._dropped += moved
                moved = 0
        with self._count_lock:
            self._written += moved
            self._queued_bytes = max(0, self._queued_bytes - taken_bytes)
            if self._unflushed_from_ns is None and first_ns is not None:
                self._unflushed_from_ns = first_ns
            self._room.notify_all()
        return moved

    def _take_queued(self, count: int) -> bool:
        """Count ``count`` messages taken from the queue; False when they are dropped (counted: the file cannot be written)."""
        with self._count_lock:
            self._queued_messages -= count
            self._taken += count
            if self._fatal:
                self._dropped += count
                return False
        return True

    def _note_span(self, first: int, last: int) -> None:
        """Widen the log-time span of the messages written to ``[first, last]``."""
        if self._start_ns is None or first < self._start_ns:
            self._start_ns = first
        if self._end_ns is None or last > self._end_ns:
            self._end_ns = last

    def _drain_block(self, topic: str, data: bytes, log_ns: np.ndarray, size: int) -> int | None:
        """Move one block (``write_block``) into the MCAP writer; return its first log time, None if it was not written."""
        count = len(log_ns)
        if not self._take_queued(count):
            return None
        entry = self._topics[topic]
        # As for single messages: log times never decrease within a channel (retimed), publish
        # time at most the log time (the original log time).
        logged = np.maximum.accumulate(np.maximum(log_ns, entry.last_log_ns))
        retimed = int(np.count_nonzero(logged != log_ns))
        try:
            self._writer.add_block(entry.channel_id, data, size, logged, log_ns, entry.count)
        except Exception as err:  # disk full and other I/O failures: a status, never the caller's crash
            self._fail(err)
            with self._count_lock:
                self._dropped += count
            return None
        self._retimed += retimed
        entry.count += count
        first, last = int(logged[0]), int(logged[-1])
        entry.last_log_ns = last
        self._bytes += len(data)
        self._note_span(first, last)
        return first

    def _drain_interleaved(self, topic: str, data: bytes, item: _Interleaved, size: int) -> int | None:
        """Move one ``write_interleaved`` item into the MCAP writer; return its first log time, None if it was not written."""
        count = item.count
        if not self._take_queued(count):
            return None
        entry, event_entry = self._topics[topic], self._topics[item.event_topic]
        # As write_block and write: log times never decrease within a channel (retimed), publish
        # time at most the log time (the original log time).
        log_ns = item.times
        logged = np.maximum.accumulate(np.maximum(log_ns, entry.last_log_ns))
        stamps = np.array(item.event_times, dtype=np.int64)
        event_logged = np.maximum.accumulate(np.maximum(stamps, event_entry.last_log_ns))
        retimed = int(np.count_nonzero(logged != log_ns)) + int(np.count_nonzero(event_logged != stamps))
        events = len(stamps)
        try:
            self._writer.add_interleaved(entry.channel_id, data, size, logged, log_ns, entry.count,
                                         event_entry.channel_id, item.positions, item.payloads,
                                         event_logged.tolist(), item.event_times, event_entry.count)
        except Exception as err:  # disk full and other I/O failures: a status, never the caller's crash
            self._fail(err)
            with self._count_lock:
                self._dropped += count
            return None
        self._retimed += retimed
        entry.count += count - events
        event_entry.count += events
        entry.last_log_ns = int(logged[-1])
        event_entry.last_log_ns = int(event_logged[-1])
        self._bytes += len(data) + item.event_bytes
        first = int(event_logged[0]) if item.positions[0] == 0 else int(logged[0])
        low = min(int(logged.min()), int(event_logged.min()))
        high = max(int(logged[-1]), int(event_logged[-1]))
        self._note_span(low, high)
        return first

    def _flush_due(self) -> bool:
        """Tell whether the messages not yet in the file (in the writer, else still queued) span ``max_unflushed_ns``/2 of log time."""
        if self.max_unflushed_ns is None:
            return False
        oldest = self._oldest_unflushed_ns()
        if oldest is None:
            return False
        newest = self._newest_queued_ns if self._newest_queued_ns is not None else self._end_ns
        return newest is not None and newest - oldest >= self.max_unflushed_ns // 2

    def _write_out(self) -> None:
        """Move the whole queue into the file and flush it, in the calling thread (call with ``_lock``)."""
        self._drain()
        if self._flushed != self._written:
            self._flush()

    def _flush(self) -> None:
        try:
            self._writer.flush()
        except Exception as err:
            self._fail(err)
            return
        with self._count_lock:
            self._flushed = self._written
            self._settled = self._taken
            self._unflushed_from_ns = None
            self._room.notify_all()
        self._last_flush = time.monotonic()

    def _write_due(self, *, eager: bool = True) -> int:
        """
        Move up to a batch of the queue into the writer and flush when due (call with ``_lock``); return how many moved.

        Not ``eager`` (``producer_writes``): only when a flush is due or a batch is waiting; the
        messages then wait in the queue instead of the open chunk, which is no nearer the file.
        """
        if not eager:
            waiting = self._queued_messages
            if waiting < _BATCH and not ((waiting or self._flushed != self._written) and (
                    time.monotonic() - self._last_flush >= self.flush_interval_s or self._flush_due())):
                return 0
        moved = self._drain(_BATCH)
        now = time.monotonic()
        if self._flushed != self._written and (
                now - self._last_flush >= self.flush_interval_s or self._flush_due()):
            self._flush()  # sets _last_flush
        return moved

    def write_queued(self) -> bool:
        """
        Do the writer thread's work now, in the calling thread: the queue into the file, flushed when due.

        The same work and flush policy as the thread's (``flush_interval_s``, ``max_unflushed_ns``); a
        producer that calls this after each of its steps writes with no hand-over to the thread (whose
        wake-ups then find nothing to do). With ``producer_writes`` the queue goes into the file only
        when a flush is due (or a batch of ``_BATCH`` messages waits): the records of several steps
        laid out at once. Returns False, doing nothing, when the thread is at work.
        """
        self._producer_seen = time.monotonic()
        if not self._lock.acquire(blocking=False):
            return False
        try:
            if not self._closed:
                eager = not self.producer_writes
                while self._write_due(eager=eager) and self._queue:
                    pass
        finally:
            self._lock.release()
        return True

    def _run(self) -> None:
        # With producer_writes the producer does the writing (write_queued): the thread looks in
        # once per flush interval, for a producer that stopped, and at once when woken (wake, close).
        period = self.flush_interval_s if self.producer_writes else _WAKE_S
        while True:
            eager = self._wake.wait(period) or not self.producer_writes
            self._wake.clear()
            if not eager and time.monotonic() - self._producer_seen < period:
                continue  # the producer is at work: it writes
            while True:
                with self._lock:
                    moved = self._write_due(eager=eager)
                    if self._stopping and not self._queue:
                        return
                if not moved or not self._queue:
                    break

    def close(self) -> dict[str, Any]:
        """
        Drain the queue, finish the MCAP file (summary, indexes, footer), write ``metadata.yaml``.

        Idempotent; returns ``status()``. A write error is reported there, not raised.
        """
        with self._lock:
            if self._closed:
                return self.status()
            self._stopping = True
        self._wake.set()
        self._thread.join()
        with self._lock:
            self._drain()
            if not self._fatal:
                try:
                    self._writer.add_metadata(
                        "rosbag2", {"serialized_metadata": metadata_text(self.metadata(), inner=True)}
                    )
                    _omit_empty_groups(self._writer, schemas=bool(self._schemas),
                                       messages=any(t.count for t in self._topics.values()))
                    self._writer.finish()
                    self._stream.flush()
                    os.fsync(self._stream.fileno())
                except Exception as err:
                    self._fail(err)
            with self._count_lock:
                self._flushed = self._written
                self._room.notify_all()
            try:
                self._stream.close()
            except OSError as err:
                self._fail(err)
            if not self._fatal:
                try:
                    write_metadata_yaml(self.folder, self.metadata())
                except OSError as err:
                    self._fail(err)
            self._closed = True
        return self.status()

    def metadata(self) -> dict[str, Any]:
        """Return the ``rosbag2_bagfile_information`` mapping for the messages written so far."""
        file = FileRecord(
            self.path.name, sum(t.count for t in self._topics.values()), self._start_ns, self._end_ns
        )
        return bagfile_information(list(self._topics.values()), [file], self.custom_data)


def params_custom_data(params: Mapping[str, Any], version: str) -> dict[str, str]:
    """Return the ``custom_data`` entries for a run: ``bistable_sim.params`` (JSON) and ``bistable_sim.version``."""
    return {"bistable_sim.params": json.dumps(dict(params), sort_keys=True), "bistable_sim.version": version}
