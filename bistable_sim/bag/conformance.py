"""
Check a bag against the MCAP specification and the rosbag2 rules ``ros2 bag`` relies on.

Reads the records itself (no MCAP library): the footer, every record of the summary section
and every Summary Offset (each must point at a non-empty group of whole records of its
opcode), the Statistics record against the messages found, and every message in the data
section (chunks decompressed) for the ``ros2`` profile rules: schemas ``ros2msg``, channels
``cdr`` with ``offered_qos_profiles`` and ``topic_type_hash`` metadata, log times never
decreasing within a channel, publish time at most the log time. ``check_rosbag2`` adds the
``metadata.yaml`` rules (format version, storage, file list, per-topic counts and times).
Each function returns a list of problems, one line each; empty means conforming.
"""

from __future__ import annotations

import itertools
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import yaml
import zstandard

MAGIC = b"\x89MCAP0\r\n"
OPCODES = {
    0x01: "Header", 0x02: "Footer", 0x03: "Schema", 0x04: "Channel", 0x05: "Message", 0x06: "Chunk",
    0x07: "MessageIndex", 0x08: "ChunkIndex", 0x09: "Attachment", 0x0A: "AttachmentIndex",
    0x0B: "Statistics", 0x0C: "Metadata", 0x0D: "MetadataIndex", 0x0E: "SummaryOffset", 0x0F: "DataEnd",
}
_SUMMARY_OFFSET = 0x0E


@dataclass
class McapFacts:
    """What ``read_mcap`` found: records of the summary, messages per channel, problems."""

    profile: str = ""
    summary: list[tuple[int, int, int]] = field(default_factory=list)
    """(opcode, offset, total length) of each summary record, Summary Offsets excluded."""
    offsets: list[tuple[int, int, int]] = field(default_factory=list)
    """(group opcode, group start, group length) of each Summary Offset."""
    schemas: dict[int, tuple[str, str]] = field(default_factory=dict)
    channels: dict[int, tuple[str, int, str, dict[str, str]]] = field(default_factory=dict)
    messages: dict[int, list[tuple[int, int]]] = field(default_factory=dict)
    """channel id -> [(log_time, publish_time)] in file order."""
    statistics: tuple[int, dict[int, int]] | None = None
    problems: list[str] = field(default_factory=list)


def _string(data: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", data, pos)
    return data[pos + 4 : pos + 4 + n].decode("utf-8"), pos + 4 + n


def _string_map(data: bytes, pos: int) -> tuple[dict[str, str], int]:
    (size,) = struct.unpack_from("<I", data, pos)
    pos += 4
    end = pos + size
    out = {}
    while pos < end:
        key, pos = _string(data, pos)
        value, pos = _string(data, pos)
        out[key] = value
    return out, pos


def _records(data: bytes, start: int, end: int) -> list[tuple[int, int, int]]:
    """(opcode, offset, total length) of the records in ``data[start:end]``; ValueError if they do not tile it."""
    found, pos = [], start
    while pos < end:
        if pos + 9 > end:
            raise ValueError(f"a record header at {pos} runs past {end}")
        opcode, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > end:
            raise ValueError(f"the {OPCODES.get(opcode, hex(opcode))} record at {pos} runs past {end}")
        found.append((opcode, pos, 9 + length))
        pos += 9 + length
    return found


def _decompress(compression: str, blob: bytes, size: int) -> bytes:
    if compression == "":
        return blob
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(blob, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(blob)
    raise ValueError(f"unknown chunk compression {compression!r}")


def _messages_in(facts: McapFacts, data: bytes, start: int, end: int, where: str) -> None:
    for opcode, pos, _length in _records(data, start, end):
        body = pos + 9
        if opcode == 0x03:
            sid, = struct.unpack_from("<H", data, body)
            name, p = _string(data, body + 2)
            encoding, _ = _string(data, p)
            facts.schemas[sid] = (name, encoding)
        elif opcode == 0x04:
            cid, sid = struct.unpack_from("<HH", data, body)
            topic, p = _string(data, body + 4)
            encoding, p = _string(data, p)
            meta, _ = _string_map(data, p)
            facts.channels[cid] = (topic, sid, encoding, meta)
        elif opcode == 0x05:
            cid, _seq, log_time, publish_time = struct.unpack_from("<HIQQ", data, body)
            facts.messages.setdefault(cid, []).append((log_time, publish_time))
        elif opcode == 0x06:
            if where != "data":
                facts.problems.append(f"a Chunk inside a chunk at {pos}")
                continue
            t0, t1, size, _crc = struct.unpack_from("<QQQI", data, body)
            compression, p = _string(data, body + 28)
            (blob_len,) = struct.unpack_from("<Q", data, p)
            records = _decompress(compression, data[p + 8 : p + 8 + blob_len], size)
            before = {cid: len(v) for cid, v in facts.messages.items()}
            _messages_in(facts, records, 0, len(records), "chunk")
            times = [t for cid, v in facts.messages.items() for t, _ in v[before.get(cid, 0):]]
            if times and (min(times) != t0 or max(times) != t1):
                facts.problems.append(f"the chunk at {pos} says log times {t0}..{t1}, its messages span "
                                      f"{min(times)}..{max(times)}")
        elif opcode == 0x01 and where == "data":
            facts.profile, _ = _string(data, body)


def read_mcap(path: str | os.PathLike[str]) -> McapFacts:
    """Read an MCAP file record by record; return what was found and the problems."""
    data = Path(path).read_bytes()
    facts = McapFacts()
    if not (data.startswith(MAGIC) and data.endswith(MAGIC)):
        facts.problems.append("the file does not start and end with the MCAP magic")
        return facts
    footer = len(data) - len(MAGIC) - 29
    opcode, length, summary_start, offset_start, _crc = struct.unpack_from("<BQQQI", data, footer)
    if opcode != 0x02 or length != 20:
        facts.problems.append("no Footer record before the closing magic")
        return facts
    data_end = summary_start or footer
    try:
        _messages_in(facts, data, len(MAGIC), data_end, "data")
        summary_end = offset_start or footer
        summary = _records(data, summary_start, summary_end) if summary_start else []
        offsets = _records(data, offset_start, footer) if offset_start else []
    except (ValueError, struct.error, zstandard.ZstdError) as err:
        facts.problems.append(f"the records do not parse: {err}")
        return facts
    facts.summary = summary
    for opcode, pos, _length in offsets:
        if opcode != _SUMMARY_OFFSET:
            facts.problems.append(f"a {OPCODES.get(opcode, hex(opcode))} record among the Summary Offsets at {pos}")
            continue
        group, start, size = struct.unpack_from("<BQQ", data, pos + 9)
        facts.offsets.append((group, start, size))
    for opcode, pos, _length in summary:
        if opcode == 0x0B:
            count, _sc, _cc, _ac, _mc, _chc, _t0, _t1, map_size = struct.unpack_from("<QHIIIIQQI", data, pos + 9)
            per = dict(struct.unpack_from("<HQ", data, pos + 9 + 46 + 10 * k) for k in range(map_size // 10))
            facts.statistics = (count, per)
    _check_offsets(facts, summary)
    _check_ros2(facts)
    return facts


def _check_offsets(facts: McapFacts, summary: list[tuple[int, int, int]]) -> None:
    starts = {pos: (opcode, length) for opcode, pos, length in summary}
    seen = set()
    for group, start, size in facts.offsets:
        name = OPCODES.get(group, hex(group))
        if size == 0:
            facts.problems.append(f"a Summary Offset for an empty {name} group")
            continue
        if group in seen:
            facts.problems.append(f"two Summary Offsets for the {name} group")
        seen.add(group)
        pos, end = start, start + size
        while pos < end:
            if pos not in starts:
                facts.problems.append(f"the {name} group's Summary Offset does not cover whole records")
                break
            opcode, length = starts[pos]
            if opcode != group:
                facts.problems.append(f"the {name} group holds a {OPCODES.get(opcode, hex(opcode))} record")
                break
            pos += length
    for opcode in {op for op, _, _ in summary} - seen:
        facts.problems.append(f"the summary's {OPCODES.get(opcode, hex(opcode))} records have no Summary Offset")


def _check_ros2(facts: McapFacts) -> None:
    if facts.profile != "ros2":
        facts.problems.append(f"the Header's profile is {facts.profile!r}, not 'ros2'")
    for sid, (name, encoding) in facts.schemas.items():
        if encoding != "ros2msg":
            facts.problems.append(f"schema {sid} ({name}) is encoded {encoding!r}, not 'ros2msg'")
    for topic, sid, encoding, meta in facts.channels.values():
        if encoding != "cdr":
            facts.problems.append(f"channel {topic} has message encoding {encoding!r}, not 'cdr'")
        if sid not in facts.schemas:
            facts.problems.append(f"channel {topic} refers to schema {sid}, which is not in the file")
        missing = {"offered_qos_profiles", "topic_type_hash"} - set(meta)
        if missing:
            facts.problems.append(f"channel {topic} lacks the metadata {', '.join(sorted(missing))}")
    for cid, times in facts.messages.items():
        topic = facts.channels.get(cid, (str(cid),))[0]
        logs = [t for t, _ in times]
        back = sum(1 for a, b in itertools.pairwise(logs) if b < a)
        if back:
            facts.problems.append(f"{topic}: log time decreases {back} times within the channel")
        late = sum(1 for log, pub in times if pub > log)
        if late:
            facts.problems.append(f"{topic}: {late} messages published after they were logged")
    if facts.statistics is None:
        facts.problems.append("the summary has no Statistics record")
        return
    count, per = facts.statistics
    found = {cid: len(v) for cid, v in facts.messages.items()}
    if count != sum(found.values()) or {k: v for k, v in per.items() if v} != found:
        facts.problems.append(f"Statistics count {count} messages ({per}), the file holds {found}")


def check_mcap(path: str | os.PathLike[str]) -> list[str]:
    """Return the problems of one MCAP file (empty: conforming)."""
    return read_mcap(path).problems


def check_rosbag2(folder: str | os.PathLike[str]) -> list[str]:
    """Return the problems of a rosbag2 MCAP bag folder: each file's, and ``metadata.yaml`` against them."""
    folder = Path(folder)
    try:
        info = yaml.safe_load((folder / "metadata.yaml").read_text(encoding="utf-8"))["rosbag2_bagfile_information"]
    except (OSError, TypeError, KeyError, yaml.YAMLError) as err:
        return [f"metadata.yaml cannot be read: {err}"]
    problems = []
    if info.get("version") != 9 or info.get("storage_identifier") != "mcap":
        problems.append(f"metadata.yaml: version {info.get('version')!r}, storage {info.get('storage_identifier')!r}")
    names = info.get("relative_file_paths") or []
    if [f.get("path") for f in info.get("files") or []] != names or not names:
        problems.append("metadata.yaml: files and relative_file_paths disagree or are empty")
    counts: dict[str, int] = {}
    first, last = None, None
    for name in names:
        facts = read_mcap(folder / name)
        problems += [f"{name}: {p}" for p in facts.problems]
        for cid, times in facts.messages.items():
            topic = facts.channels[cid][0]
            counts[topic] = counts.get(topic, 0) + len(times)
            logs = [t for t, _ in times]
            if logs:
                first = min(logs) if first is None else min(first, min(logs))
                last = max(logs) if last is None else max(last, max(logs))
    listed = {t["topic_metadata"]["name"]: t["message_count"] for t in info.get("topics_with_message_count") or []}
    if {t: n for t, n in listed.items() if n} != counts:
        problems.append(f"metadata.yaml counts {listed}, the files hold {counts}")
    if sum(counts.values()) != info.get("message_count"):
        problems.append(f"metadata.yaml message_count {info.get('message_count')}, the files hold {sum(counts.values())}")
    if first is not None:
        start = info.get("starting_time", {}).get("nanoseconds_since_epoch")
        duration = info.get("duration", {}).get("nanoseconds")
        if start != first or duration != last - first:
            problems.append(f"metadata.yaml starts at {start} for {duration} ns, the messages at {first} for "
                            f"{last - first} ns")
    return problems
