"""Tests of bistable_sim.bag.reader: fast and rosbags paths agree, metadata, events, errors."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import IndexType, Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter

from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recorder import BagRecorder

N = 2500
COMMANDS = ["belt_speed", "", "normal_load", "event storm: 10001 events in one step"]


def make_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    states = np.zeros(n, dtype=cdr.STATE_DTYPE)
    states["stamp_ns"] = np.arange(n, dtype=np.int64) * 2_000_000 + 7
    states["segment"] = np.arange(n) // 800
    for name in cdr.FLOAT_FIELDS:
        states[name] = rng.normal(size=n)
    states["phase"] = rng.integers(0, 4, n)
    states["stick"] = states["phase"] == 1
    return states


def event_payload(store, i: int, command: str) -> bytes:
    types = store.types
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=i, nanosec=5), frame_id="belt"
    )
    msg = types[schemas.STICK_SLIP_EVENT](
        header=header,
        segment=i // 2,
        kind=i % 9,
        tau=0.5 * i,
        z=-1.0 + i,
        z_dot=0.25,
        contact_force=2.0,
        phase_before=1,
        phase_after=0,
        belt_speed=0.75,
        normal_load=0.3,
        command=command,
        value=float(i),
    )
    return bytes(store.serialize_cdr(msg, schemas.STICK_SLIP_EVENT))


def record_full(folder: Path, states: np.ndarray, store, *, params: dict | None = None) -> None:
    custom = {
        "bistable_sim.params": json.dumps(params or {"V": 0.8, "n": 0.3}),
        "bistable_sim.version": "0.1.0",
    }
    float64 = store.types[schemas.FLOAT64]
    with BagRecorder(folder, custom_data=custom) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        rec.add_topic("/events", schemas.STICK_SLIP_EVENT)
        rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
        # The first frame_id differs, so one chunk mixes payload layouts (the per-message fallback).
        payloads = cdr.encode_states(states[:3], "b") + cdr.encode_states(states[3:], "belt")
        for i, payload in enumerate(payloads):
            log = 10**12 + int(states["stamp_ns"][i]) + (5 if i % 2 else 0)
            rec.write("/state", payload, log)
            if i % 600 == 0:
                k = i // 600
                rec.write("/events", event_payload(store, k, COMMANDS[k % len(COMMANDS)]), log + 1)
                rec.write(
                    "/cmd/belt_speed", bytes(store.serialize_cdr(float64(data=0.1 * k), schemas.FLOAT64)), log
                )


@pytest.fixture(scope="module")
def store():
    return schemas.typestore()


@pytest.fixture(scope="module")
def bag(tmp_path_factory, store):
    folder = tmp_path_factory.mktemp("reader") / "run"
    states = make_states(N)
    record_full(folder, states, store)
    return folder, states


def test_fast_and_rosbags_paths_agree_with_what_was_written(bag):
    folder, states = bag
    fast = reader.read_states(folder)
    slow = reader.read_states(folder, fast=False)
    assert fast.dtype == reader.STATES_DTYPE and fast.shape == (N,)
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states)
    expected_log = 10**12 + states["stamp_ns"] + np.where(np.arange(N) % 2, 5, 0)
    np.testing.assert_array_equal(fast["log_time_ns"], expected_log)


def test_bare_mcap_reads_like_the_folder(bag):
    folder, _ = bag
    np.testing.assert_array_equal(reader.read_states(folder / "run_0.mcap"), reader.read_states(folder))
    np.testing.assert_array_equal(
        reader.read_states(folder / "run_0.mcap", fast=False), reader.read_states(folder)
    )
    meta = reader.read_metadata(folder / "run_0.mcap")
    assert meta["params"] == {"V": 0.8, "n": 0.3} and meta["ros_distro"] is None


def test_progress_reaches_the_total(bag):
    folder, _ = bag
    for fast in (True, False):
        calls: list[tuple[int, int]] = []
        reader.read_states(
            folder, fast=fast, progress=lambda done, total, calls=calls: calls.append((done, total))
        )
        assert calls[-1] == (N, N)
        assert [d for d, _ in calls] == sorted(d for d, _ in calls) and len(calls) > 1


def test_read_events(bag):
    folder, _ = bag
    events, commands = reader.read_events(folder)
    k = np.arange(5)
    assert events.dtype == reader.EVENTS_DTYPE and events.shape == (5,)
    np.testing.assert_array_equal(events["kind"], k % 9)
    np.testing.assert_array_equal(events["stamp_ns"], k * 10**9 + 5)
    np.testing.assert_array_equal(events["segment"], k // 2)
    np.testing.assert_array_equal(events["value"], k.astype(float))
    assert events["log_time_ns"][0] == 10**12 + 7 + 1
    assert commands == [COMMANDS[i % len(COMMANDS)] for i in range(5)]


def test_read_metadata_and_topic(bag):
    folder, _ = bag
    meta = reader.read_metadata(folder)
    assert meta["params"] == {"V": 0.8, "n": 0.3} and meta["version"] == "0.1.0"
    assert meta["ros_distro"] == "kilted"
    assert meta["topics"]["/state"] == {"type": schemas.SLIDER_STATE, "message_count": N}
    assert meta["topics"]["/events"]["message_count"] == 5
    assert meta["message_count"] == N + 10
    assert meta["start_ns"] == 10**12 + 7 and meta["duration_ns"] == meta["end_ns"] - meta["start_ns"]
    cmds = reader.read_topic(folder, "/cmd/belt_speed")
    assert [round(m.data, 12) for _, m in cmds] == [round(0.1 * k, 12) for k in range(5)]
    assert [t for t, _ in cmds] == sorted(t for t, _ in cmds)


def test_bag_written_by_rosbags_reads_the_same(tmp_path, store):
    states = make_states(3000, seed=4)
    path = tmp_path / "rosbags_bag"
    with RosbagsWriter(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/sim/state", schemas.SLIDER_STATE, typestore=store)
        other = writer.add_connection("/clock", schemas.CLOCK, typestore=store)
        clock = store.types[schemas.CLOCK](clock=store.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0))
        for i, payload in enumerate(cdr.encode_states(states, "frame")):
            writer.write(conn, 1000 + i, payload)
            writer.write(other, 1000 + i, bytes(store.serialize_cdr(clock, schemas.CLOCK)))
    fast = reader.read_states(path)
    np.testing.assert_array_equal(fast, reader.read_states(path, fast=False))
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states)


def test_mcap_without_message_indexes_is_scanned(tmp_path):
    states = make_states(1000, seed=5)
    path = tmp_path / "noindex.mcap"
    with path.open("wb") as f:
        writer = Writer(f, chunk_size=4096, index_types=IndexType.CHUNK)
        writer.start(profile="ros2")
        sid = writer.register_schema(
            schemas.SLIDER_STATE, "ros2msg", schemas.mcap_schema(schemas.SLIDER_STATE).encode()
        )
        fid = writer.register_schema(
            schemas.FLOAT64, "ros2msg", schemas.mcap_schema(schemas.FLOAT64).encode()
        )
        state_ch = writer.register_channel("/s", "cdr", sid)
        float_ch = writer.register_channel("/f", "cdr", fid)
        for i, payload in enumerate(cdr.encode_states(states)):
            writer.add_message(state_ch, log_time=2 * i, data=payload, publish_time=2 * i)
            writer.add_message(
                float_ch, log_time=2 * i + 1, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=0
            )
        writer.finish()
    fast = reader.read_states(path)
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states)
    np.testing.assert_array_equal(fast["log_time_ns"], 2 * np.arange(1000))
    # rosbags 0.11.9 finds messages through the message indexes only and reads none here.


def odd_payloads(store, states: np.ndarray) -> list[bytes]:
    """Payloads of every layout the fast path must decode or hand to rosbags, cycling through them."""
    payloads = []
    for i, row in enumerate(states):
        kind = i % 6
        if kind == 0:
            payload = cdr.encode_states(row[None], "belt")[0]
        elif kind == 1:
            payload = cdr.encode_states(row[None], "")[0]
        elif kind == 2:
            payload = cdr.encode_states(row[None], "abcdefgh")[0] + b"\x00\x00"  # trailing padding
        elif kind == 3:
            msg = rosbags_message(store, row, "belt")
            payload = bytes(store.serialize_cdr(msg, schemas.SLIDER_STATE, little_endian=False))
        elif kind == 4:
            raw = bytearray(cdr.encode_states(row[None], "belt")[0])
            raw[-1] = 2 * raw[-1]  # a CDR bool byte other than 1 is True too
            payload = bytes(raw)
        else:
            payload = cdr.encode_states(row[None], "b")[0]
        payloads.append(payload)
    return payloads


def rosbags_message(store, row, frame_id: str):
    types = store.types
    sec, nanosec = divmod(int(row["stamp_ns"]), 10**9)
    header = types["std_msgs/msg/Header"](
        stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=frame_id
    )
    return types[schemas.SLIDER_STATE](
        header=header,
        segment=int(row["segment"]),
        phase=int(row["phase"]),
        stick=bool(row["stick"]),
        **{name: float(row[name]) for name in cdr.FLOAT_FIELDS},
    )


@pytest.mark.parametrize("limit", [1, 10**9])
def test_chunks_mixing_payload_layouts_and_topics_read_like_rosbags(tmp_path, store, monkeypatch, limit):
    # limit 1 decodes chunk by chunk, 10**9 all chunks at once.
    monkeypatch.setattr(reader._Pending, "LIMIT", limit)
    states = make_states(1500, seed=6)
    folder = tmp_path / "odd"
    float64 = store.types[schemas.FLOAT64]
    with BagRecorder(folder, chunk_size=4096) as rec:
        rec.add_topic("/a", schemas.SLIDER_STATE)
        rec.add_topic("/b", schemas.SLIDER_STATE)
        rec.add_topic("/f", schemas.FLOAT64)
        for i, payload in enumerate(odd_payloads(store, states)):
            # Two state topics, out of log-time order between them, and other records in between.
            rec.write("/a" if i % 3 else "/b", payload, 10**9 + 1000 * i - (500 if i % 3 == 0 else 0))
            if i % 7 == 0:
                rec.write("/f", bytes(store.serialize_cdr(float64(data=float(i)), schemas.FLOAT64)), 10**9)
    fast = reader.read_states(folder)
    slow = reader.read_states(folder, fast=False)
    assert fast.shape == (1500,)
    np.testing.assert_array_equal(fast, slow)
    np.testing.assert_array_equal(fast["stick"].view(np.uint8), slow["stick"].view(np.uint8))  # 0/1 only
    order = np.argsort(10**9 + 1000 * np.arange(1500) - np.where(np.arange(1500) % 3 == 0, 500, 0))
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states[order])


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_chunk_compression_and_chunks_bigger_than_a_batch(tmp_path, monkeypatch, compression):
    monkeypatch.setattr(reader._Pending, "LIMIT", 1000)  # every 64 KiB chunk outgrows the batch buffer
    states = make_states(3000, seed=9)
    folder = tmp_path / compression
    with BagRecorder(folder, compression=compression, chunk_size=64 * 1024) as rec:
        rec.add_topic("/s", schemas.SLIDER_STATE)
        for i, payload in enumerate(cdr.encode_states(states)):
            rec.write("/s", payload, 5 + i)
    fast = reader.read_states(folder)
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states)
    np.testing.assert_array_equal(fast, reader.read_states(folder, fast=False))


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_chunk_that_does_not_decompress_is_a_bag_error(tmp_path, compression):
    folder = tmp_path / compression
    with BagRecorder(folder, compression=compression) as rec:
        rec.add_topic("/s", schemas.SLIDER_STATE)
        for i, payload in enumerate(cdr.encode_states(make_states(50))):
            rec.write("/s", payload, i)
    mcap = folder / f"{compression}_0.mcap"
    index = reader.open_bag(folder).summaries[0].chunk_indexes[0]
    raw = bytearray(mcap.read_bytes())
    data_at = index.chunk_start_offset + index.chunk_length - index.compressed_size
    raw[data_at : data_at + 16] = bytes(16)  # the compressed stream's header
    mcap.write_bytes(bytes(raw))
    with pytest.raises(BagError, match="cannot be decompressed"):
        reader.read_states(folder)


def test_chunk_shorter_than_its_header_says_is_a_bag_error(tmp_path):
    folder = tmp_path / "short"
    with BagRecorder(folder, compression="none") as rec:
        rec.add_topic("/s", schemas.SLIDER_STATE)
        for i, payload in enumerate(cdr.encode_states(make_states(50))):
            rec.write("/s", payload, i)
    mcap = folder / "short_0.mcap"
    start = reader.open_bag(folder).summaries[0].chunk_indexes[0].chunk_start_offset
    raw = bytearray(mcap.read_bytes())
    size_at = start + 9 + 16  # opcode, record length, start and end time, then the uncompressed size
    raw[size_at : size_at + 8] = (int.from_bytes(raw[size_at : size_at + 8], "little") + 1).to_bytes(8, "little")
    mcap.write_bytes(bytes(raw))
    with pytest.raises(BagError, match=r"holds \d+ bytes of records, its header says"):
        reader.read_states(folder)


@pytest.mark.parametrize("change", [-700, 700])
def test_summary_message_counts_off_still_read_every_state(bag, monkeypatch, change):
    folder, states = bag
    opened = reader.open_bag(folder)
    info = opened.topics["/state"]
    topics = {**opened.topics, "/state": reader.TopicInfo(info.name, info.msgtype, info.message_count + change)}
    monkeypatch.setattr(reader, "open_bag", lambda path: replace(opened, topics=topics))
    fast = reader.read_states(folder)
    np.testing.assert_array_equal(fast[list(cdr.STATE_DTYPE.names)], states)


def test_bag_errors(tmp_path, bag):
    folder, _ = bag
    with pytest.raises(BagError, match="does not exist"):
        reader.open_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no metadata\.yaml and no \.mcap"):
        reader.open_bag(tmp_path / "empty")
    cut = tmp_path / "cut"
    shutil.copytree(folder, cut)
    (cut / "metadata.yaml").unlink()
    with pytest.raises(BagError, match=r"no metadata\.yaml .*recover_bag"):
        reader.open_bag(cut)
    mcap = cut / "run_0.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])
    with pytest.raises(BagError, match=r"truncated .*recover_bag"):
        reader.read_states(mcap)
    text = tmp_path / "x.mcap"
    text.write_text("not an mcap file")
    with pytest.raises(BagError, match="not an MCAP file"):
        reader.open_bag(text)
    lost = tmp_path / "lost"
    shutil.copytree(folder, lost)
    (lost / "run_0.mcap").unlink()
    with pytest.raises(BagError, match="lacks the files"):
        reader.open_bag(lost)


def test_missing_topics_and_bad_params(tmp_path, store):
    path = tmp_path / "only_cmd"
    with BagRecorder(path, custom_data={"bistable_sim.params": "{nope"}) as rec:
        rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
    with pytest.raises(
        BagError, match="no topic of type bistable_sim_msgs/msg/SliderState; its topics: /cmd"
    ):
        reader.read_states(path)
    with pytest.raises(BagError, match="no topic of type bistable_sim_msgs/msg/StickSlipEvent"):
        reader.read_events(path)
    with pytest.raises(BagError, match="no topic /state"):
        reader.read_topic(path, "/state")
    with pytest.raises(BagError, match="not valid JSON"):
        reader.read_metadata(path)


def test_rosbags_reads_the_bag_without_rclpy_or_the_interface_package(bag, tmp_path):
    # Types come from msg_schemas/*.msg: no built bistable_sim_msgs, no rclpy, no ament index.
    folder, states = bag
    out = tmp_path / "read.npy"
    code = (
        "import sys; sys.modules['rclpy'] = None; sys.modules['bistable_sim_msgs'] = None; "
        "import numpy as np; from bistable_sim.bag import reader; "
        f"rows = reader.read_states({str(folder)!r}, fast=False); "
        f"events, commands = reader.read_events({str(folder / 'run_0.mcap')!r}); "
        f"np.save({str(out)!r}, rows); print(len(events)); print('|'.join(commands))"
    )
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    events, commands = reader.read_events(folder)
    assert done.stdout.splitlines() == [str(len(events)), "|".join(commands)] and len(events) > 0
    np.testing.assert_array_equal(np.load(out)[list(cdr.STATE_DTYPE.names)], states)
