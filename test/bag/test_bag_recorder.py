"""Tests of bistable_sim.bag.recorder: the bag it writes reads back with rosbags and mcap."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recorder import BagRecorder, qos_profile_yaml

REPO = Path(__file__).resolve().parents[2]
N_STATES = 3000


def make_states(n: int) -> np.ndarray:
    states = np.zeros(n, dtype=cdr.STATE_DTYPE)
    states["stamp_ns"] = np.arange(n, dtype=np.int64) * 1_000_000
    states["tau"] = np.arange(n) * 0.01
    states["z"] = np.sin(states["tau"])
    states["z_dot"] = np.cos(states["tau"])
    states["phase"] = np.arange(n) % 4
    states["stick"] = states["phase"] == 1
    states["segment"] = np.arange(n) // 1000
    return states


def record_run(folder: Path, store, *, chunk_size: int = 32 * 1024) -> tuple[np.ndarray, list[float]]:
    states = make_states(N_STATES)
    speeds = [0.5, 0.75, 1.25]
    custom = {"bistable_sim.params": json.dumps({"V": 0.5}), "bistable_sim.version": "0.1.0"}
    with BagRecorder(folder, custom_data=custom, chunk_size=chunk_size) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE, qos_profile=qos_profile_yaml(depth=100))
        rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
        rec.add_topic("/state", schemas.SLIDER_STATE)
        float64 = store.types[schemas.FLOAT64]
        for i, payload in enumerate(cdr.encode_states(states)):
            rec.write("/state", payload, 10**9 + int(states["stamp_ns"][i]))
            if i % 1000 == 0:
                value = speeds[i // 1000]
                data = bytes(store.serialize_cdr(float64(data=value), schemas.FLOAT64))
                rec.write("/cmd/belt_speed", data, 10**9 + int(states["stamp_ns"][i]), publish_time_ns=5)
    return states, speeds


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rec") / "run"
    store = schemas.typestore()
    states, speeds = record_run(folder, store)
    return folder, states, speeds, store


def test_folder_layout_and_metadata_yaml(recorded):
    folder, states, speeds, _ = recorded
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "kilted"
    assert info["relative_file_paths"] == ["run_0.mcap"]
    assert info["message_count"] == N_STATES + len(speeds)
    assert info["files"] == [
        {
            "path": "run_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 10**9},
            "duration": {"nanoseconds": int(states["stamp_ns"][-1])},
            "message_count": N_STATES + len(speeds),
        }
    ]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/state"]["message_count"] == N_STATES
    assert topics["/cmd/belt_speed"]["message_count"] == len(speeds)
    meta = topics["/state"]["topic_metadata"]
    assert meta["type"] == schemas.SLIDER_STATE and meta["serialization_format"] == "cdr"
    assert meta["offered_qos_profiles"][0]["depth"] == 100
    assert meta["type_description_hash"] == schemas.type_hash(schemas.SLIDER_STATE)
    assert topics["/cmd/belt_speed"]["topic_metadata"]["offered_qos_profiles"] == []
    assert json.loads(info["custom_data"]["bistable_sim.params"]) == {"V": 0.5}


def test_rosbags_reads_the_folder(recorded):
    folder, states, speeds, store = recorded
    with AnyReader([folder], default_typestore=store) as reader:
        assert reader.message_count == N_STATES + len(speeds)
        topics = reader.topics
        assert topics["/state"].msgtype == schemas.SLIDER_STATE and topics["/state"].msgcount == N_STATES
        conns = [c for c in reader.connections if c.topic == "/state"]
        assert conns[0].ext.offered_qos_profiles[0].depth == 100
        got = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]
        stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in got]
        assert stamps == states["stamp_ns"].tolist()
        assert [m.z for m in got] == states["z"].tolist()
        assert {m.header.frame_id for m in got} == {"belt"}
        cmd = [c for c in reader.connections if c.topic == "/cmd/belt_speed"]
        values = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(connections=cmd)]
        assert values == speeds


def test_mcap_reader_reads_the_file(recorded):
    folder, states, speeds, _ = recorded
    with (folder / "run_0.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        assert header.profile == "ros2" and header.library.startswith("bistable_sim-")
        summary = reader.get_summary()
        assert summary.statistics.message_count == N_STATES + len(speeds)
        assert len(summary.chunk_indexes) > 5
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        assert max(c.uncompressed_size for c in summary.chunk_indexes) < 40 * 1024
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        assert meta["bistable_sim"]["bistable_sim.version"] == "0.1.0"
        assert yaml.safe_load(meta["rosbag2"]["serialized_metadata"])["message_count"] == N_STATES + len(
            speeds
        )
        decoded = list(reader.iter_decoded_messages(topics=["/state"]))
        assert [d.decoded_message.segment for d in decoded] == states["segment"].tolist()
        assert [d.message.sequence for d in decoded] == list(range(N_STATES))
        cmd = list(reader.iter_decoded_messages(topics=["/cmd/belt_speed"]))
        assert [d.decoded_message.data for d in cmd] == speeds
        assert {d.message.publish_time for d in cmd} == {5}


def test_concurrent_writers_lose_nothing(tmp_path):
    states = make_states(4000)
    payloads = cdr.encode_states(states)
    rec = BagRecorder(tmp_path / "mt")
    rec.add_topic("/state", schemas.SLIDER_STATE)

    def feed(part: int) -> None:
        for i in range(part, len(payloads), 4):
            rec.write("/state", payloads[i], int(states["stamp_ns"][i]))

    threads = [threading.Thread(target=feed, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    status = rec.close()
    assert status["messages_written"] == 4000 and status["messages_dropped"] == 0 and status["errors"] == 0
    assert rec.close() == status
    with AnyReader([tmp_path / "mt"], default_typestore=schemas.typestore()) as reader:
        logged = [(log, raw) for _, log, raw in reader.messages()]
    # Arrival order decides where the threads' interleaved times go: log times never decrease.
    assert [log for log, _ in logged] == sorted(log for log, _ in logged)
    decoded = cdr.decode_states([raw for _, raw in logged])
    np.testing.assert_array_equal(np.sort(decoded, order="stamp_ns"), states)


def test_bad_writes_are_counted_not_raised_and_recording_goes_on(tmp_path):
    states = make_states(3)
    good = cdr.encode_states(states)
    rec = BagRecorder(tmp_path / "bad")
    rec.add_topic("/state", schemas.SLIDER_STATE)
    rec.write("/state", good[0], 10)
    rec.write("/nope", b"x", 0)
    assert "undeclared topic /nope" in rec.status()["last_error"]
    rec.write("/state", good[1], -1)
    rec.write("/state", good[1], 1.5)
    rec.write("/state", "not bytes", 11)
    rec.write("/state", good[1], 12, publish_time_ns=2**64)
    rec.write("/state", good[1], np.int64(20))
    rec.write("/state", bytearray(good[2]), 30)
    status = rec.close()
    assert status["messages_dropped"] == 5 and status["errors"] == 5 and not status["write_failed"]
    assert status["messages_written"] == 3 and status["topics"] == {"/state": 3}
    assert "publish_time_ns must be in [0, 2**64)" in status["last_error"]
    rec.write("/state", good[0], 40)
    assert rec.status()["messages_dropped"] == 6 and rec.status()["errors"] == 5
    with AnyReader([tmp_path / "bad"], default_typestore=schemas.typestore()) as reader:
        got = [(t, raw) for _, t, raw in reader.messages()]
    assert [t for t, _ in got] == [10, 20, 30]
    np.testing.assert_array_equal(cdr.decode_states([raw for _, raw in got]), states)


def test_queue_overflow_drops_without_blocking(tmp_path):
    rec = BagRecorder(tmp_path / "q", max_queued=5)
    rec.add_topic("/state", schemas.SLIDER_STATE)
    payload = cdr.encode_states(make_states(1))[0]
    with rec._lock:  # hold the writer thread off so the queue fills
        for i in range(8):
            rec.write("/state", payload, i)
        status = rec.status()
    assert status["messages_queued"] == 5 and status["messages_dropped"] == 3
    assert "queue full" in status["last_error"]
    assert rec.close()["messages_written"] == 5


def test_bad_setup_raises(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    with pytest.raises(BagError, match="already exists"):
        BagRecorder(tmp_path / "full")
    with pytest.raises(BagError, match="compression must be"):
        BagRecorder(tmp_path / "c", compression="gzip")
    with pytest.raises(BagError, match="custom_data"):
        BagRecorder(tmp_path / "d", custom_data={"a": 1})
    with BagRecorder(tmp_path / "e") as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        with pytest.raises(BagError, match="already recorded as"):
            rec.add_topic("/state", schemas.FLOAT64)
        with pytest.raises(BagError, match="unknown message type"):
            rec.add_topic("/x", "nope_msgs/msg/Nope")
        with pytest.raises(BagError, match="qos_profile"):
            rec.add_topic("/y", schemas.FLOAT64, qos_profile="history: [")
    with pytest.raises(BagError, match="closed"):
        rec.add_topic("/z", schemas.FLOAT64)


FULL_DISK_CHILD = """
import resource, signal, sys
import numpy as np
from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.recorder import BagRecorder
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))
states = np.zeros(50_000, dtype=cdr.STATE_DTYPE)
states["z"] = np.random.default_rng(0).normal(size=states.size)
rec = BagRecorder(sys.argv[1], flush_interval_s=0.01)
rec.add_topic("/state", schemas.SLIDER_STATE)
for i, p in enumerate(cdr.encode_states(states)):
    rec.write("/state", p, i)
status = rec.close()
print(status["errors"], status["messages_written"], status["messages_dropped"], status["last_error"])
"""


def test_full_disk_is_a_status_not_a_crash(tmp_path):
    result = subprocess.run(
        [sys.executable, "-c", FULL_DISK_CHILD, str(tmp_path / "full")],
        capture_output=True,
        text=True,
        cwd=REPO,
        check=False,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    errors, written, dropped, message = result.stdout.split(maxsplit=3)
    assert int(errors) >= 1 and int(dropped) > 0 and int(written) + int(dropped) == 50_000
    assert "File too large" in message
    assert not (tmp_path / "full" / "metadata.yaml").exists()


def test_params_custom_data_round_trips(tmp_path):
    from bistable_sim.bag.reader import read_metadata
    from bistable_sim.bag.recorder import params_custom_data

    custom = params_custom_data({"V": 0.5, "n": 0.25}, "0.1.0")
    assert json.loads(custom["bistable_sim.params"]) == {"V": 0.5, "n": 0.25}
    with BagRecorder(tmp_path / "p", custom_data=custom) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        rec.write("/state", cdr.encode_states(make_states(1))[0], 1)
    meta = read_metadata(tmp_path / "p")
    assert meta["params"] == {"V": 0.5, "n": 0.25} and meta["version"] == "0.1.0"


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_write_block_writes_the_file_write_writes(tmp_path, compression):
    # The same messages as one block per run between commands, or one by one: the same file,
    # byte for byte (records, chunk boundaries, message indexes, summary), and it conforms.
    from bistable_sim.bag.conformance import check_rosbag2

    store = schemas.typestore()
    float64 = store.types[schemas.FLOAT64]
    states = make_states(N_STATES)
    buffer, size = cdr.encode_buffer(states)
    payloads = cdr.encode_states(states)
    log = 10**9 + states["stamp_ns"]
    log[1500:1510] = log[1490]  # equal log times, and earlier ones (retimed) below
    log[2000:2003] -= 2 * 10**6
    files = {}
    for mode in ("write", "block"):
        folder = tmp_path / mode / "run"
        with BagRecorder(folder, custom_data={"k": "v"}, chunk_size=4096, compression=compression,
                         flush_interval_s=10.0) as rec:  # no flush by the wall clock: chunks by size only
            rec.add_topic("/state", schemas.SLIDER_STATE)
            rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
            for start in range(0, N_STATES, 700):
                end = min(N_STATES, start + 700)
                if mode == "write":
                    for i in range(start, end):
                        rec.write("/state", payloads[i], int(log[i]))
                else:
                    rec.write_block("/state", buffer[start * size:end * size], size, log[start:end])
                data = bytes(store.serialize_cdr(float64(data=float(start)), schemas.FLOAT64))
                rec.write("/cmd/belt_speed", data, int(log[end - 1]))
        status = rec.status()
        assert status["messages_written"] == N_STATES + 5 and status["messages_dropped"] == 0
        assert status["messages_retimed"] == 11
        assert check_rosbag2(folder) == []
        files[mode] = (folder / "run_0.mcap").read_bytes()
        np.testing.assert_array_equal(reader.read_states(folder)[list(cdr.STATE_DTYPE.names)],
                                      states[list(cdr.STATE_DTYPE.names)])
    assert files["write"] == files["block"]


def test_write_block_refuses_bad_blocks_and_counts_them(tmp_path):
    states = make_states(10)
    buffer, size = cdr.encode_buffer(states)
    with BagRecorder(tmp_path / "bad") as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        rec.write_block("/state", buffer[:-1], size, states["stamp_ns"])
        rec.write_block("/state", buffer, size, states["stamp_ns"] - 1)
        rec.write_block("/state", buffer, size, states["stamp_ns"].astype(float))
        rec.write_block("/nowhere", buffer, size, states["stamp_ns"])
        rec.write_block("/state", buffer, size, states["stamp_ns"])
    status = rec.status()
    assert status["messages_written"] == 10 and status["messages_dropped"] == 40 and status["errors"] == 40
    assert status["messages_queued"] == 0


def test_write_queued_writes_in_the_calling_thread_and_flushes_when_due(tmp_path):
    states = make_states(600)
    buffer, size = cdr.encode_buffer(states)
    # flushed when the unflushed messages span half of max_unflushed_ns of log time (not by the wall clock)
    with BagRecorder(tmp_path / "inline", flush_interval_s=10.0, max_unflushed_ns=200_000_000) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        for start in range(0, 600, 50):
            rec.write_block("/state", buffer[start * size:(start + 50) * size], size,
                            states["stamp_ns"][start:start + 50])
            mark = rec.mark()
            while not rec.write_queued():  # False only while the writer thread is at work
                pass
            status = rec.status()
            assert status["messages_queued"] == 0 and status["messages_written"] == start + 50
            # 50 states span 49 ms of log time: a flush is due once the unflushed ones span 100 ms
            if (start + 50) % 150 == 0:
                assert rec.in_file(mark) and status["messages_flushed"] == start + 50
    np.testing.assert_array_equal(reader.read_states(tmp_path / "inline")["z"], states["z"])


def test_producer_writes_waits_for_the_flush_and_writes_the_same_file(tmp_path):
    # producer_writes: write_queued leaves the queue alone until a flush is due (the unflushed
    # messages span half of max_unflushed_ns of log time), then writes and flushes it all: the
    # same file, byte for byte, as writing after every step, with the same messages in the file
    # after every step.
    states = make_states(600)
    buffer, size = cdr.encode_buffer(states)
    float64 = schemas.typestore().types[schemas.FLOAT64]
    files, flushed = {}, {}
    for producer_writes in (False, True):
        folder = tmp_path / str(producer_writes) / "run"
        seen = []
        with BagRecorder(folder, flush_interval_s=10.0, max_unflushed_ns=100_000_000, chunk_size=4096,
                         producer_writes=producer_writes) as rec:
            rec.add_topic("/state", schemas.SLIDER_STATE)
            rec.add_topic("/clock", schemas.FLOAT64)
            for start in range(0, 600, 5):  # 5 states per step, 4 ms of log time
                stamp = int(states["stamp_ns"][start + 4])
                clock = bytes(schemas.typestore().serialize_cdr(float64(data=stamp), schemas.FLOAT64))
                with rec._lock:  # a step's messages queued whole: the eager thread never takes half a step
                    rec.write_block("/state", buffer[start * size:(start + 5) * size], size,
                                    states["stamp_ns"][start:start + 5])
                    rec.write("/clock", clock, stamp)
                while not rec.write_queued():  # False only while the writer thread is at work
                    pass
                status = rec.status()
                seen.append(status["messages_flushed"])
                if producer_writes:
                    assert status["messages_written"] == status["messages_flushed"]
                    assert status["messages_queued"] == 6 * (start // 5 + 1) - status["messages_flushed"]
        files[producer_writes] = (folder / "run_0.mcap").read_bytes()
        flushed[producer_writes] = seen
    assert files[True] == files[False]
    assert flushed[True] == flushed[False] and 0 < flushed[True][-1] < 720
    assert len(set(flushed[True])) > 10  # flushed step after step, not only at the end


@pytest.mark.parametrize("chunk_size", [1024, 4096, 32 * 1024])
def test_chunks_and_message_indexes_are_mcaps_writers(tmp_path, chunk_size):
    # The same schemas, channels and messages through mcap's own Writer: the same chunks (records
    # inside, boundaries: closed after the message that takes a chunk past chunk_size, even when
    # the schema records alone already do) and the same message indexes.
    from mcap.records import Chunk, MessageIndex
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    from bistable_sim.bag.recorder import _INDEX_TYPES

    states = make_states(1200)
    buffer, size = cdr.encode_buffer(states)
    payloads = cdr.encode_states(states)
    store = schemas.typestore()
    float64 = store.types[schemas.FLOAT64]
    topics = [("/state", schemas.SLIDER_STATE), ("/events", schemas.STICK_SLIP_EVENT),
              ("/cmd/belt_speed", schemas.FLOAT64)]
    commands = {i: bytes(store.serialize_cdr(float64(data=i / 7), schemas.FLOAT64)) for i in range(0, 1200, 97)}
    with BagRecorder(tmp_path / "own", chunk_size=chunk_size, compression="none", flush_interval_s=10.0) as rec:
        for topic, msgtype in topics:
            rec.add_topic(topic, msgtype)
        for start in range(0, 1200, 97):
            rec.write("/cmd/belt_speed", commands[start], int(states["stamp_ns"][start]))
            end = min(1200, start + 97)
            rec.write_block("/state", buffer[start * size:end * size], size, states["stamp_ns"][start:end])
    with (tmp_path / "mcap.mcap").open("wb") as f:
        writer = Writer(f, chunk_size=chunk_size, compression=CompressionType.NONE, index_types=_INDEX_TYPES)
        writer.start(profile="ros2", library="x")
        channels = {}
        for topic, msgtype in topics:
            schema_id = writer.register_schema(msgtype, schemas.SCHEMA_ENCODING, schemas.mcap_schema(msgtype).encode())
            channels[topic] = writer.register_channel(topic, schemas.MESSAGE_ENCODING, schema_id, {
                "offered_qos_profiles": "", "topic_type_hash": schemas.type_hash(msgtype)})
        counts = {topic: 0 for topic in channels}
        for start in range(0, 1200, 97):
            stamp = int(states["stamp_ns"][start])
            writer.add_message(channels["/cmd/belt_speed"], stamp, commands[start], stamp, counts["/cmd/belt_speed"])
            counts["/cmd/belt_speed"] += 1
            for i in range(start, min(1200, start + 97)):
                stamp = int(states["stamp_ns"][i])
                writer.add_message(channels["/state"], stamp, payloads[i], stamp, counts["/state"])
                counts["/state"] += 1
        writer.finish()

    def chunks(path):
        with path.open("rb") as f:
            return [(r.data, r.message_start_time, r.message_end_time) if isinstance(r, Chunk)
                    else (r.channel_id, r.records) for r in StreamReader(f, emit_chunks=True).records
                    if isinstance(r, (Chunk, MessageIndex))]

    own, theirs = chunks(tmp_path / "own" / "own_0.mcap"), chunks(tmp_path / "mcap.mcap")
    assert len(own) == len(theirs) and own == theirs


def _events_between(states: np.ndarray, positions: list[int]) -> list[tuple[int, bytes, int]]:
    """StickSlipEvent payloads going after the first ``positions[i]`` states, of varying sizes."""
    from bistable_sim.sim.records import EventRecord, encode_events

    stamps = [int(states["stamp_ns"][min(p, len(states) - 1)]) for p in positions]
    records = [EventRecord(stamp_ns=s, segment=0, kind=i % 5, tau=i * 0.1, z=0.5, z_dot=-0.25, contact_force=1.0,
                           phase_before=0, phase_after=1, belt_speed=0.5, normal_load=1.0,
                           command="belt_speed" * (i % 3), value=i / 3)
               for i, s in enumerate(stamps)]
    return [(p, payload, s) for p, payload, s in zip(positions, encode_events(records), stamps, strict=True)]


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_write_interleaved_writes_the_file_of_blocks_and_messages(tmp_path, compression):
    # A block with events between its messages (at the start, together, at the end, retimed
    # ones), as the node records a tick: the same file, byte for byte, as write_block of each
    # run and write of each event, in chunks closed on the way and at flushes.
    from bistable_sim.bag.conformance import check_rosbag2

    states = make_states(N_STATES)
    buffer, size = cdr.encode_buffer(states)
    log = 10**9 + states["stamp_ns"]
    log[1500:1510] = log[1490]
    log[2000:2003] -= 2 * 10**6
    steps = [(0, 700, [0, 0, 5, 333, 700]), (700, 1400, [0, 250, 251, 251]), (1400, 2100, [100, 600, 610]),
             (2100, 2100 + 1, [1]), (2101, N_STATES, [])]
    files, statuses = {}, {}
    for mode in ("pieces", "interleaved"):
        folder = tmp_path / mode / "run"
        with BagRecorder(folder, chunk_size=4096, compression=compression, flush_interval_s=10.0) as rec:
            rec.add_topic("/state", schemas.SLIDER_STATE)
            rec.add_topic("/events", schemas.STICK_SLIP_EVENT)
            for lo, hi, positions in steps:
                events = _events_between(states[lo:hi], positions)
                if lo == 1400:
                    events[1] = (events[1][0], events[1][1], events[0][2] - 5)  # earlier than the last: retimed
                with rec._lock:  # a step queued whole
                    if mode == "pieces":
                        rec._write_pieces("/state", buffer[lo * size:hi * size], size, log[lo:hi], "/events", events)
                    else:
                        rec.write_interleaved("/state", buffer[lo * size:hi * size], size, log[lo:hi], "/events",
                                              events)
                    if mode == "interleaved" and positions and hi - lo > 1:
                        assert len(rec._queue) == 1  # one item, not a block per run and a message per event
                assert rec.sync(30.0)
        statuses[mode] = {k: v for k, v in rec.status().items() if k != "path"}
        assert check_rosbag2(folder) == []
        files[mode] = (folder / "run_0.mcap").read_bytes()
    assert statuses["pieces"] == statuses["interleaved"]
    assert statuses["interleaved"]["messages_written"] == N_STATES + 13 and statuses["interleaved"]["messages_retimed"] == 12
    assert files["pieces"] == files["interleaved"]
    got = reader.read_states(tmp_path / "interleaved" / "run")
    np.testing.assert_array_equal(got["z"], states["z"])


def test_write_interleaved_drops_what_the_pieces_would(tmp_path):
    # Anything write_block or write would refuse goes in piece by piece: the good pieces are
    # written, the bad ones dropped and counted as they would be.
    states = make_states(100)
    buffer, size = cdr.encode_buffer(states)
    good = _events_between(states, [10, 50])
    cases = [
        ("/state", buffer, [good[0], (50, "not bytes", good[1][2])], 101, 1),
        ("/state", buffer, [good[0], (50, good[1][1], -1)], 101, 1),
        ("/state", buffer[:-1], good, 52, 50),  # only the last run is short
        ("/nowhere", buffer, good, 2, 100),
    ]
    for k, (topic, data, events, written, dropped) in enumerate(cases):
        with BagRecorder(tmp_path / f"bad{k}") as rec:
            rec.add_topic("/state", schemas.SLIDER_STATE)
            rec.add_topic("/events", schemas.STICK_SLIP_EVENT)
            rec.write_interleaved(topic, data, size, states["stamp_ns"], "/events", events)
        status = rec.status()
        assert (status["messages_written"], status["messages_dropped"]) == (written, dropped), k
        assert status["errors"] == dropped and status["messages_queued"] == 0
