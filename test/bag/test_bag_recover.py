"""Tests of bistable_sim.bag.recover: bags cut off at any byte are rebuilt from their complete chunks."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rosbags.highlevel import AnyReader, AnyReaderError

from bistable_sim.bag import cdr, reader, schemas
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recorder import BagRecorder
from bistable_sim.bag.recover import recover_bag

REPO = Path(__file__).resolve().parents[2]
N = 6000


def index_states(n: int) -> np.ndarray:
    states = np.zeros(n, dtype=cdr.STATE_DTYPE)
    states["z"] = np.arange(n)
    states["stamp_ns"] = np.arange(n) * 1000
    states["tau"] = np.random.default_rng(1).normal(size=n)
    return states


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    folder = tmp_path_factory.mktemp("orig") / "run"
    store = schemas.typestore()
    float64 = store.types[schemas.FLOAT64]
    with BagRecorder(folder, custom_data={"bistable_sim.params": '{"V": 0.6}'}) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE)
        rec.add_topic("/cmd/normal_load", schemas.FLOAT64)
        for i, payload in enumerate(cdr.encode_states(index_states(N))):
            rec.write("/state", payload, 10_000 + i)
            if i % 1000 == 500:
                rec.write(
                    "/cmd/normal_load",
                    bytes(store.serialize_cdr(float64(data=i), schemas.FLOAT64)),
                    10_000 + i,
                )
    return folder


def chunk_layout(mcap: Path) -> list[tuple[int, int, int]]:
    """
    Return (end offset, message count, /cmd/normal_load messages) of every chunk of a complete MCAP file, in file order.

    Where chunks end depends on the recorder's flushes, which run on wall time as well as on
    size (``flush_interval_s``): an event may land in the chunk after its state's, so the
    recovered counts per topic are read from the layout, not assumed.
    """
    from mcap.data_stream import ReadDataStream

    layout = []
    with mcap.open("rb") as f:
        summary = SeekingReader(f).get_summary()
        cmd = {cid for cid, ch in summary.channels.items() if ch.topic == "/cmd/normal_load"}
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(index.chunk_start_offset + 9)
            messages = [r for r in breakup_chunk(Chunk.read(ReadDataStream(f))) if isinstance(r, Message)]
            layout.append((index.chunk_start_offset + index.chunk_length, len(messages),
                           sum(m.channel_id in cmd for m in messages)))
    return layout


def cut_positions(original: Path) -> list[int]:
    size = (original / "run_0.mcap").stat().st_size
    ends = [end for end, _, _ in chunk_layout(original / "run_0.mcap")]
    rng = np.random.default_rng(42)
    return sorted({*rng.integers(200, size - 1, 5).tolist(), ends[3], ends[3] - 1, ends[3] + 1, 9, size - 30})


def test_truncated_bags_are_refused_then_recovered(original, tmp_path):
    mcap = original / "run_0.mcap"
    data = mcap.read_bytes()
    layout = chunk_layout(mcap)
    full = reader.read_states(original)
    store = schemas.typestore()
    for cut in cut_positions(original):
        bag = tmp_path / f"cut_{cut}"
        bag.mkdir()
        (bag / f"cut_{cut}_0.mcap").write_bytes(data[:cut])
        with pytest.raises(BagError, match="recover_bag"):
            reader.open_bag(bag)
        with pytest.raises(BagError, match="recover_bag"):
            reader.read_states(bag / f"cut_{cut}_0.mcap")
        with pytest.raises(AnyReaderError):
            AnyReader([bag / f"cut_{cut}_0.mcap"]).open()

        result = recover_bag(bag)
        expected = sum(count for end, count, _ in layout if end <= cut)
        events = sum(cmds for end, _, cmds in layout if end <= cut)
        assert result.dst == tmp_path / f"cut_{cut}_recovered"
        assert result.messages == expected, cut
        if expected == 0:
            # Cut before the first complete chunk: a valid, empty bag without topics.
            assert reader.read_metadata(result.dst)["message_count"] == 0
            with pytest.raises(BagError, match="no topic of type"):
                reader.read_states(result.dst)
            continue
        states = reader.read_states(result.dst)
        assert states.size + result.topics.get("/cmd/normal_load", 0) == expected
        assert result.topics.get("/cmd/normal_load", 0) == events
        np.testing.assert_array_equal(states, full[: states.size])
        np.testing.assert_array_equal(reader.read_states(result.dst, fast=False), states)
        with AnyReader([result.dst], default_typestore=store) as rosbags_reader:
            assert rosbags_reader.message_count == expected
        meta = reader.read_metadata(result.dst)
        assert meta["message_count"] == expected and meta["params"] == {"V": 0.6}
        if expected == N + 6:
            # Cut in the summary: the data section ended (DataEnd), nothing is lost.
            assert result.files[0].complete and result.bytes_lost == 0
        else:
            assert result.files[0].complete is False and result.files[0].stop_reason
            assert result.bytes_lost == cut - result.files[0].stopped_at >= 0
        assert (bag / f"cut_{cut}_0.mcap").read_bytes() == data[:cut]


def test_complete_bag_recovers_everything(original, tmp_path):
    result = recover_bag(original, tmp_path / "copy")
    assert result.messages == N + 6 and result.files[0].complete and result.bytes_lost == 0
    np.testing.assert_array_equal(reader.read_states(tmp_path / "copy"), reader.read_states(original))
    meta = reader.read_metadata(tmp_path / "copy")
    assert meta["topics"] == reader.read_metadata(original)["topics"]


def test_folder_without_metadata_and_bare_file(original, tmp_path):
    bare = tmp_path / "alone.mcap"
    shutil.copy(original / "run_0.mcap", bare)
    result = recover_bag(bare)
    assert result.dst == tmp_path / "alone_recovered" and result.messages == N + 6
    assert reader.read_metadata(result.dst)["params"] == {"V": 0.6}


def test_recover_errors(original, tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        recover_bag(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match=r"no \.mcap file"):
        recover_bag(tmp_path / "empty")
    (tmp_path / "junk.mcap").write_bytes(b"hello world, not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(tmp_path / "junk.mcap", tmp_path / "junk_out")
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "x").write_text("x")
    with pytest.raises(BagError, match="already exists"):
        recover_bag(original, tmp_path / "taken")
    with pytest.raises(BagError, match="outside the source"):
        recover_bag(original, original / "inner")


FULL_DISK_CHILD = """
import resource, signal, sys
import numpy as np
from bistable_sim.bag import cdr, schemas
from bistable_sim.bag.recorder import BagRecorder
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (150_000, 150_000))
states = np.zeros(40_000, dtype=cdr.STATE_DTYPE)
states["z"] = np.arange(states.size)
states["tau"] = np.random.default_rng(0).normal(size=states.size)
rec = BagRecorder(sys.argv[1], flush_interval_s=0.01)
rec.add_topic("/state", schemas.SLIDER_STATE)
for i, p in enumerate(cdr.encode_states(states)):
    rec.write("/state", p, i)
print(rec.close()["errors"])
"""


def test_full_disk_recording_is_recoverable(tmp_path):
    folder = tmp_path / "full"
    done = subprocess.run(
        [sys.executable, "-c", FULL_DISK_CHILD, str(folder)],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert done.returncode == 0 and int(done.stdout) >= 1, done.stderr
    assert (folder / "full_0.mcap").stat().st_size <= 150_000
    result = recover_bag(folder)
    states = reader.read_states(result.dst)
    assert 100 < states.size < 40_000 and result.messages == states.size
    np.testing.assert_array_equal(states["z"], np.arange(states.size))


FULL_DISK_RECOVER_CHILD = """
import resource, signal, sys
from bistable_sim.bag.errors import BagError
from bistable_sim.bag.recover import recover_bag
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
try:
    recover_bag(sys.argv[1], sys.argv[2])
except BagError as err:
    print("BagError", err)
"""


def test_failed_recovery_leaves_nothing_and_retry_works(original, tmp_path):
    """Issue 15 item 6: a recovery that fails midway (full disk) leaves no folder; the retry succeeds."""
    dst = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", FULL_DISK_RECOVER_CHILD, str(original), str(dst)],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("BagError") and "File too large" in done.stdout, done.stdout
    assert list(tmp_path.iterdir()) == []
    result = recover_bag(original, dst)
    assert result.messages == N + 6 and sorted(p.name for p in dst.iterdir()) == ["metadata.yaml", "out_0.mcap"]
    np.testing.assert_array_equal(reader.read_states(dst), reader.read_states(original))


def test_non_mcap_input_leaves_nothing(tmp_path):
    (tmp_path / "junk.mcap").write_bytes(b"hello world, not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(tmp_path / "junk.mcap")
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_bytes(b"\x89MCAP")
    with pytest.raises(BagError, match="not an MCAP file"):
        recover_bag(bag, tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag", "junk.mcap"]


@pytest.mark.parametrize("dst", ["/proc/x", "/proc/self/nothere/x", "/sys/x", "FILE/x"])
def test_unwritable_destination_is_a_bag_error(original, tmp_path, dst):
    (tmp_path / "FILE").write_text("a file, not a folder")
    with pytest.raises(BagError, match="cannot create"):
        recover_bag(original, dst.replace("FILE", str(tmp_path / "FILE")))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


def test_mcap_inside_its_bag_folder_recovers_beside_the_folder(original, tmp_path):
    bag = tmp_path / "run"
    shutil.copytree(original, bag)
    result = recover_bag(bag / "run_0.mcap")
    assert result.dst == tmp_path / "run_0_recovered" and result.messages == N + 6
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_0.mcap"]
    with pytest.raises(BagError, match="outside the source"):
        recover_bag(bag / "run_0.mcap", bag / "inner")


@pytest.mark.parametrize("field", ["custom_data: oops", "relative_file_paths: 5", "relative_file_paths: ['../x']"])
def test_metadata_fields_of_the_wrong_type_are_ignored(original, tmp_path, field):
    """Found by the fuzz test: custom_data 'oops' raised AttributeError; metadata.yaml is only a hint."""
    import yaml

    bag = tmp_path / "run"
    shutil.copytree(original, bag)
    doc = yaml.safe_load((bag / "metadata.yaml").read_text())
    key, value = field.split(": ", 1)
    doc["rosbag2_bagfile_information"][key] = yaml.safe_load(value)
    (bag / "metadata.yaml").write_text(yaml.safe_dump(doc))
    result = recover_bag(bag, tmp_path / "out")
    assert result.messages == N + 6
    np.testing.assert_array_equal(reader.read_states(tmp_path / "out"), reader.read_states(original))
