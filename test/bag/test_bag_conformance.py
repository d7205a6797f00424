"""MCAP and rosbag2 conformance of the recorder's bags, checked by reading the records ourselves."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.writer import Writer

from bistable_sim.bag import cdr, conformance, reader, schemas
from bistable_sim.bag.recorder import BagRecorder, qos_profile_yaml

GROUPS = {"Schema", "Channel", "Statistics", "ChunkIndex", "MetadataIndex"}


def states(n: int) -> np.ndarray:
    rows = np.zeros(n, dtype=cdr.STATE_DTYPE)
    rows["stamp_ns"] = np.arange(n) * 5_000_000
    rows["z"] = np.linspace(0.0, 1.0, n)
    return rows


def group_names(facts: conformance.McapFacts) -> set[str]:
    return {conformance.OPCODES[group] for group, _, _ in facts.offsets}


def test_recorded_bag_conforms_and_every_summary_group_is_pointed_at(tmp_path):
    folder = tmp_path / "run"
    with BagRecorder(folder, custom_data={"k": "v"}, chunk_size=4096) as rec:
        rec.add_topic("/state", schemas.SLIDER_STATE, qos_profile=qos_profile_yaml(depth=200))
        rec.add_topic("/cmd/belt_speed", schemas.FLOAT64)
        for i, payload in enumerate(cdr.encode_states(states(2000))):
            rec.write("/state", payload, 10**9 + 5_000_000 * i)
    assert conformance.check_rosbag2(folder) == []
    facts = conformance.read_mcap(folder / "run_0.mcap")
    assert group_names(facts) == GROUPS  # no Attachment Index: the recorder writes no attachments
    assert all(size > 0 for _, _, size in facts.offsets)
    assert facts.profile == "ros2" and facts.statistics[0] == 2000
    (state_channel,) = [cid for cid, ch in facts.channels.items() if ch[0] == "/state"]
    assert [log for log, _ in facts.messages[state_channel]] == [10**9 + 5_000_000 * i for i in range(2000)]


@pytest.mark.parametrize("topics", [0, 1])
def test_bag_without_messages_has_no_summary_offset_for_an_empty_group(tmp_path, topics):
    folder = tmp_path / "empty"
    with BagRecorder(folder) as rec:
        if topics:
            rec.add_topic("/state", schemas.SLIDER_STATE)
    facts = conformance.read_mcap(folder / "empty_0.mcap")
    assert facts.problems == []
    expected = {"Statistics", "MetadataIndex"} | ({"Schema", "Channel"} if topics else set())
    assert group_names(facts) == expected
    assert reader.open_bag(folder).message_count == 0


def test_the_check_finds_what_mcaps_writer_does_by_default(tmp_path):
    # mcap 1.6.0 points a Summary Offset at an empty Attachment Index group: the check must say so.
    path = tmp_path / "plain.mcap"
    with path.open("wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        sid = writer.register_schema(schemas.FLOAT64, "ros2msg", schemas.mcap_schema(schemas.FLOAT64).encode())
        cid = writer.register_channel("/x", "cdr", sid, {"offered_qos_profiles": "", "topic_type_hash": "h"})
        writer.add_message(cid, log_time=20, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=30)
        writer.add_message(cid, log_time=10, data=b"\x00\x01\x00\x00" + bytes(8), publish_time=10)
        writer.finish()
    problems = conformance.check_mcap(path)
    assert "a Summary Offset for an empty AttachmentIndex group" in problems
    assert "/x: log time decreases 1 times within the channel" in problems
    assert "/x: 1 messages published after they were logged" in problems


def test_recorder_keeps_log_times_rising_per_channel_and_publish_before_log(tmp_path):
    folder = tmp_path / "order"
    payloads = cdr.encode_states(states(4))
    with BagRecorder(folder) as rec:
        rec.add_topic("/a", schemas.SLIDER_STATE)
        rec.add_topic("/b", schemas.SLIDER_STATE)
        rec.write("/a", payloads[0], 100)
        rec.write("/b", payloads[1], 50)  # another channel may be earlier
        rec.write("/a", payloads[2], 90, 80)  # earlier than its channel's last: logged at 100
        rec.write("/a", payloads[3], 200, 300)  # published after logged: publish time = log time
        status = rec.close()
    assert status["messages_retimed"] == 1 and status["messages_dropped"] == 0
    assert conformance.check_rosbag2(folder) == []
    facts = conformance.read_mcap(folder / "order_0.mcap")
    a = next(cid for cid, ch in facts.channels.items() if ch[0] == "/a")
    assert facts.messages[a] == [(100, 100), (100, 80), (200, 200)]
